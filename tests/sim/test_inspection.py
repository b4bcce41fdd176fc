"""An unattended inspection and its fault tests."""

import math
import re

import numpy as np
import pytest

import netpen
from netpen.brain.estimator import EstimatorParams
from netpen.brain.frontend import VELOCITY_TIMEOUT_S
from netpen.brain.mission_records import MissionParams
from netpen.frames import wrap_angle
from netpen.scenario import compiled_engine_unsupported, default_inspection_scenario
from netpen.vehicle_config import load_vehicle_config


@pytest.fixture(scope="module")
def inspection():
    # the compiled engine: the same run as the reference to 1e-9 on every column and event
    # (tests/sim/test_compiled_engine.py), about six times faster; with plan "fixed" (mission timing
    # is python-only; on the default inspection "fastest" keeps the planned order and direction, so
    # it is the same mission: tests/brain/test_mission_timing.py)
    return netpen.simulate(
        default_inspection_scenario().with_changes(**{"sim.engine": "compiled", "mission.plan": "fixed"})
    )


def test_default_inspection_completes_unattended(inspection):
    m = inspection.metrics
    assert m["mission_outcome"] == "completed", m["mission_events"]
    assert m["abort_reason"] == ""
    assert m["coverage_fraction"] >= 0.95
    assert m["min_true_distance_m"] >= 1.5
    assert not m["collided"]
    bands = m["depth_bands_m"]
    assert bands[0] == 3.0 and bands[-1] == 12.0 and m["bands_completed"] == len(bands)


def test_estimator_halves_the_raw_fit_error(inspection):
    m = inspection.metrics
    assert m["distance_error_rms_m"] <= 0.5 * m["raw_fit_distance_error_rms_m"]


def test_every_transition_has_a_reason(inspection):
    events = inspection.metrics["mission_events"]
    transitions = [e for e in events if " -> " in e]  # notes read "t s (phase continues): reason"
    assert all(e.split(": ", 1)[1].strip() for e in transitions)
    phases = [e.split(" -> ")[1].split(":")[0] for e in transitions]
    order = [p for p in phases if p in ("search", "acquire", "follow")]
    assert order[:1] == ["search"] and "acquire" in order and "follow" in order and phases[-1] == "done"
    assert order.index("acquire") < order.index("follow")
    assert all(": " in e and len(e.split(": ", 1)[1]) > 5 for e in events)


# -- faults: each one, 150 s into the follow phase of a one-band mission ----------------------

FAULT_T_S = 150.0
MISSION = MissionParams()  # the supervisor's defaults, which the inspection scenario keeps
NAV = EstimatorParams()
ESCAPE = ": escaping away from the net to the surface"
TRANSITION = re.compile(r"^([0-9.]+) s (\w+) -> (\w+): (.+)$")


def _faulted(scenario_changes: dict | None = None, **faults):
    """The default inspection (its sea, DVL and start) on one band at 3 m, a fault at 150 s.

    On the compiled engine where it injects the fault (the same run as the reference to 1e-9,
    faults included: tests/sim/test_compiled_engine.py), else on the python engine.
    """
    band = {"duration_s": 400.0, "mission.depths_m": [3.0], "mission.plan": "fixed"}
    s = default_inspection_scenario().with_changes(**{**band, **(scenario_changes or {})})
    s = s.with_changes(**{f"faults.{k}": v for k, v in faults.items()})
    if compiled_engine_unsupported(s) is None:
        s = s.with_changes(**{"sim.engine": "compiled"})
    return netpen.simulate(s)


def _events_after(r, t0):
    return [e for e in r.metrics["mission_events"] if float(e.split(" s ")[0]) >= t0]


def _transitions(r, t0=-math.inf):
    """(t, from, to, reason) of every phase change at or after t0."""
    out = []
    for e in r.metrics["mission_events"]:
        m = TRANSITION.match(e)
        if m and float(m[1]) >= t0:
            out.append((float(m[1]), m[2], m[3], m[4]))
    return out


def _ping_period_s():
    return 1.0 / default_inspection_scenario().dvl.rate_hz


def _at(r, name, t):
    return r.column(name)[np.searchsorted(r.column("t_s"), t - 1e-9)]


def _working_at_the_fault(r):
    before = r.column("t_s") < FAULT_T_S
    assert r.column("phase")[before][-1] == "follow", "the fault must hit a vehicle at work"


def _carries_on_following(r):
    """The mission goes on: no phase change after the fault, and the 400 s run ends mid-lap."""
    t = r.column("t_s")
    assert _transitions(r, FAULT_T_S) == []
    assert set(r.column("phase")[t >= FAULT_T_S]) == {"follow"}
    assert t[-1] == pytest.approx(400.0)
    assert r.metrics["mission_outcome"] == "incomplete" and r.metrics["abort_reason"] == ""


def _ends_at_the_surface_bow_away(r):
    """Aborted, at the surface (the supervisor's 0.5 m), the bow turned from the net."""
    assert r.column("phase")[-1] == "aborted"
    assert _transitions(r)[-1][1:] == ("abort", "aborted", "at the surface")
    assert r.column("down_m")[-1] < 0.5
    bow_off_the_net = wrap_angle(r.column("yaw_rad")[-1] - r.column("psi_true_rad")[-1])
    assert abs(bow_off_the_net) > math.pi / 2


def test_dvl_frozen_aborts_to_the_surface():
    r = _faulted(dvl_frozen_from_s=FAULT_T_S)
    _working_at_the_fault(r)
    assert not r.metrics["collided"]
    (t_abort, src, dst, reason), (_, _, last, _) = _transitions(r, FAULT_T_S)
    assert (src, dst, reason) == ("follow", "abort", "DVL frozen: its messages repeat")
    # detected on the frozen_pings-th repeat, at the next control tick
    assert FAULT_T_S < t_abort <= FAULT_T_S + (NAV.frozen_pings + 0.5) * _ping_period_s()
    t = r.column("t_s")
    assert set(r.column("nav_status")[t >= t_abort]) == {"dvl_frozen"}
    assert "dvl_frozen" not in set(r.column("nav_status")[t < FAULT_T_S])
    assert last == "aborted" and r.column("phase")[-1] == "aborted"
    assert r.column("down_m")[-1] < 0.5
    assert r.metrics["mission_outcome"] == "aborted"
    assert r.metrics["abort_reason"] == "DVL frozen: its messages repeat"
    assert r.metrics["verdict_status"] == "failed"
    assert r.metrics["verdict"].startswith("FAILED: mission aborted: DVL frozen")


def test_all_beams_lost_for_ten_seconds_coasts_through():
    end = FAULT_T_S + 10.0
    r = _faulted(dvl_blackout_s=[FAULT_T_S, end])
    _working_at_the_fault(r)
    assert not r.metrics["collided"]
    assert r.metrics["min_true_distance_m"] >= MISSION.min_distance_m
    _carries_on_following(r)
    t, status = r.column("t_s"), r.column("nav_status")
    dark = (t >= FAULT_T_S) & (t < end)
    assert np.all(r.column("beams_used")[dark] == 0)
    # no fit: "ok" for a second, then coasting on the filter until coast_limit_s, then "lost"
    assert set(status[dark & (t > FAULT_T_S + 1.0)]) <= {"coasting", "lost"}
    assert "coasting" in set(status[dark])
    assert set(status[dark & (t < FAULT_T_S + NAV.coast_limit_s - 0.5)]) <= {"ok", "coasting"}
    # coasting holds the slow average of the horizontal thrust (plus 30 N astern when u_d < 0)
    stale = dark & (r.column("velocity_stale") == 1.0)
    # stale once no velocity came for VELOCITY_TIMEOUT_S, until the DVL is back
    control_hz = default_inspection_scenario().sim.control_hz
    assert stale.sum() >= (end - FAULT_T_S - VELOCITY_TIMEOUT_S) * control_hz - 1
    assert any("holding the last horizontal thrust" in e for e in _events_after(r, FAULT_T_S))
    # while the references still move (coasting on the filter) the held average, once they are at
    # rest (the net lost) only the force that holds against the estimated current
    at_rest = (r.column("u_d_mps") == 0.0) & (r.column("v_d_mps") == 0.0)
    coasting = stale & ~at_rest
    astern = np.where(r.column("u_d_mps")[coasting] < 0, -30.0, 0.0)
    assert coasting.any() and np.ptp(r.column("tau_cmd_x_n")[coasting] - astern) < 1e-9
    assert np.ptp(r.column("tau_cmd_y_n")[coasting]) < 1e-9
    hover = stale & at_rest
    if hover.any():
        psi = r.column("yaw_rad")[hover]
        x, y = r.column("tau_cmd_x_n")[hover], r.column("tau_cmd_y_n")[hover]
        north, east = x * np.cos(psi) - y * np.sin(psi), x * np.sin(psi) + y * np.cos(psi)
        s = default_inspection_scenario()
        upstream = math.radians(s.current.toward_deg) + math.pi
        off = np.angle(np.exp(1j * (np.arctan2(east, north) - upstream)))
        assert np.all(np.abs(off) < math.radians(20.0))  # against the current (0.35 m/s toward 090)
        c = s.current.speed_mps
        assert np.all(np.abs(np.hypot(north, east) / (250.0 * c + 350.0 * c * c) - 1.0) < 0.3)
    # the DVL back: a fresh fit within a few pings, and velocity feedback again
    back = t >= end + 5 * _ping_period_s()
    assert set(status[back]) == {"ok"}
    assert np.all(r.column("velocity_stale")[back] == 0.0)
    assert np.max(r.column("beams_used")[back]) == 4


# The thesis's laws (the seakeeping additions off, as in tests/golden/cases.py): with the adaptive
# margin the vehicle follows farther from the net, where fish drop a beam now and then, so a
# 3-beam navigation coasts for a ping; and surge priority holds a current step long enough that
# the mission aborts without backing off first. Both are what those laws are for; these two tests
# check the fault handling, so they keep the sequence they were written for.
SEAKEEPING_LAWS = ("wave_filter", "current_feedforward", "adaptive_distance")
SEAKEEPING_LAWS += ("surge_priority", "current_speedup")
SEAKEEPING_OFF = {f"seakeeping.{k}": False for k in SEAKEEPING_LAWS}


def test_one_stuck_beam_is_rejected():
    r = _faulted(SEAKEEPING_OFF, dvl_stuck_beam=2, dvl_stuck_range_m=2.0, dvl_stuck_from_s=FAULT_T_S)
    _working_at_the_fault(r)
    assert not r.metrics["collided"]
    t = r.column("t_s")
    assert np.all(r.column("range_2_m")[t > FAULT_T_S + 0.5 * _ping_period_s()] == 2.0)  # the fault
    rejected = [e for e in _events_after(r, FAULT_T_S) if "beam 2 rejected (stuck" in e]
    assert len(rejected) == 1
    t_rejected = float(rejected[0].split(" s ")[0])
    # a range that repeats exactly for stuck_pings pings is stuck
    assert t_rejected <= FAULT_T_S + (NAV.stuck_pings + 0.5) * _ping_period_s()
    assert np.max(r.column("beams_used")[t > t_rejected]) == 3  # never 4 again: navigation on 3 beams
    assert np.max(r.column("beams_used")[(t > FAULT_T_S - 50) & (t < FAULT_T_S)]) == 4
    assert set(r.column("nav_status")[t >= FAULT_T_S]) == {"ok"}
    _carries_on_following(r)
    late = t > 200
    err = (r.column("d_est_m") - r.column("d_true_m"))[late]
    assert np.all(np.isfinite(err))
    assert np.sqrt(np.mean(err**2)) < 0.1  # still navigating well on 3 beams


BRAIN_OUTPUTS = ("tau_cmd_x_n", "tau_cmd_y_n", "tau_cmd_z_n", "tau_cmd_n_nm", "psi_d_rad", "u_d_mps",
                 "v_d_mps", "depth_d_m", "d_est_m", "u_est_mps", "v_est_mps", "tau_x_n", "tau_y_n",
                 *(f"thrust_{i}_n" for i in range(1, 7)))  # fmt: skip


def test_nan_fields_are_ignored():
    end = FAULT_T_S + 5.0
    r = _faulted(dvl_nan_s=[FAULT_T_S, end])
    _working_at_the_fault(r)
    assert not r.metrics["collided"]
    after = _events_after(r, FAULT_T_S)
    assert after[0].startswith(f"{FAULT_T_S:.1f} s (follow continues): DVL message with NaN ranges")
    t = r.column("t_s")
    bad = (t >= FAULT_T_S) & (t < end)
    assert np.all(np.isnan(r.column("range_1_m")[bad]))  # the fault: every range NaN, flagged valid
    assert np.all(r.column("beams_used")[bad] == 0)  # no NaN beam enters a fit
    for name in BRAIN_OUTPUTS:  # and no NaN reaches an estimate, a reference or a thruster
        assert np.all(np.isfinite(r.column(name)[t >= FAULT_T_S])), name
    assert set(r.column("nav_status")[t >= FAULT_T_S]) == {"ok", "coasting"}  # 5 s < coast_limit_s
    assert set(r.column("nav_status")[t >= end + 5 * _ping_period_s()]) == {"ok"}
    _carries_on_following(r)


def test_one_thruster_failed_escapes_and_surfaces():
    r = _faulted(thruster_failed=1, thruster_failed_from_s=FAULT_T_S)
    _working_at_the_fault(r)
    assert not r.metrics["collided"]
    t = r.column("t_s")
    # the physics: thruster 1 spins down with its time constant, and stays off
    tau_s = load_vehicle_config("argus-mini").thrusters.time_constant_s
    off = t >= FAULT_T_S
    f1 = np.abs(r.column("thrust_1_n")[off])
    assert f1[0] > 10.0  # it was working
    assert np.all(np.diff(f1) <= 1e-12)
    assert np.all(f1 <= f1[0] * np.exp(-(t[off] - FAULT_T_S) / tau_s) + 1e-9)
    after = _events_after(r, FAULT_T_S)
    assert any("thruster(s) 1 report failure" in e for e in after)
    (t_abort, src, dst, reason), _ = _transitions(r, FAULT_T_S)
    assert (src, dst) == ("follow", "abort")
    assert reason == "thruster(s) 1 failed: too little thrust left to work near the net" + ESCAPE
    assert FAULT_T_S <= t_abort < FAULT_T_S + 0.5  # the ESC telemetry of the same tick
    assert r.metrics["mission_outcome"] == "aborted" and r.metrics["abort_reason"] == reason
    _ends_at_the_surface_bow_away(r)


def test_current_step_to_half_a_metre_per_second():
    r = _faulted(
        {"current.speed_mps": 0.0, **SEAKEEPING_OFF},
        current_step_at_s=FAULT_T_S,
        current_step_speed_mps=0.5,
        current_step_toward_deg=90.0,
    )
    _working_at_the_fault(r)
    assert not r.metrics["collided"]
    # the step pushes the vehicle onto the net at its reverse thrust's limit (212 N = the drag at
    # 0.5 m/s): it backs off with the safety floor pushing at full thrust, the thrusters stay
    # saturated and the net keeps closing, and the mission's watch on that escapes
    (t_back, *back), (t_abort, *abort) = _transitions(r, FAULT_T_S)[:2]
    assert back[:2] == ["follow", "back_off"]
    closer = float(re.fullmatch(r"([0-9.]+) m from the net, closer than 1.5 m", back[2])[1])
    assert closer < MISSION.min_distance_m
    assert abort[:2] == ["back_off", "abort"]
    m = re.fullmatch(r"thrusters saturated for ([0-9]+) s and ([0-9.]+) m lost to the net" + ESCAPE, abort[2])
    assert m, abort[2]
    assert int(m[1]) >= MISSION.overpowered_s and float(m[2]) >= MISSION.overpowered_loss_m
    t = r.column("t_s")
    before = (t > t_abort - MISSION.overpowered_s) & (t <= t_abort)
    assert np.mean(r.column("horizontal_scale")[before]) < MISSION.overpowered_scale  # the log agrees
    assert t_back < t_abort < t_back + MISSION.back_off_limit_s
    assert r.metrics["mission_outcome"] == "aborted" and r.metrics["abort_reason"] == abort[2]
    _ends_at_the_surface_bow_away(r)


CURRENT_ESCAPE = re.compile(
    r"current ([0-9.]+) m/s onto the net toward ([0-9]+) deg beyond the vehicle's ([0-9.]+) m/s" + ESCAPE
)


@pytest.mark.parametrize("floor", [True, False], ids=["floor", "mission-only"])
def test_deformed_cage_in_half_a_metre_per_second(floor):
    s = default_inspection_scenario().with_changes(
        **{
            "net.current_deformation": True,
            "current.speed_mps": 0.5,
            "duration_s": 1500.0,
            "safety.enabled": floor,
        }
    )
    r = netpen.simulate(s)
    assert not r.metrics["collided"]
    reason = r.metrics["abort_reason"]
    assert r.metrics["mission_outcome"] == "aborted", reason
    t_abort, src, dst, why = next(tr for tr in _transitions(r) if tr[2] == "abort")
    assert why == reason and src in ("acquire", "follow", "step_depth", "back_off")
    t = r.column("t_s")
    if floor:
        # the safety floor's measure: the current onto the downstream wall is beyond the away thrust
        m = CURRENT_ESCAPE.fullmatch(reason)
        assert m, reason
        onto, toward, limit = float(m[1]), float(m[2]), float(m[3])
        assert onto >= limit - 0.005 and onto <= 0.5 + 0.05  # rounded to cm/s; the truth is 0.5 m/s
        assert abs(math.degrees(wrap_angle(math.radians(toward - 90.0)))) < 60.0  # the wall it flows onto
        assert r.metrics["verdict"].count("beyond the vehicle") >= 1
    else:
        # without the floor the mission's own watch: saturated thrusters lose ground to the downstream wall
        m = re.fullmatch(
            r"thrusters saturated for ([0-9]+) s and ([0-9.]+) m lost to the net" + ESCAPE, reason
        )
        assert m, reason
        assert int(m[1]) >= MISSION.overpowered_s and float(m[2]) >= MISSION.overpowered_loss_m
        before = (t > t_abort - MISSION.overpowered_s) & (t <= t_abort)
        assert np.mean(r.column("horizontal_scale")[before]) < MISSION.overpowered_scale  # the log agrees
        assert _at(r, "d_est_m", t_abort) < s.guidance.distance_m - MISSION.overpowered_loss_m
    after = t > t_abort
    d_true = r.column("d_true_m")
    if floor:
        # it leaves upstream, bow into the current, where its ahead thrust (0.61 m/s) still beats the
        # 0.5 m/s sea: the downstream wall falls behind, slowly, and never comes back
        upstream = math.radians(s.current.toward_deg + 180.0)
        late = t > t_abort + 15.0  # a half turn takes about 8 s
        off_upstream = [abs(wrap_angle(psi - upstream)) for psi in r.column("yaw_rad")[late]]
        assert max(off_upstream) < math.radians(30.0)
        assert np.nanmin(d_true[after]) > s.safety.min_distance_m  # the floor holds through the turn
        assert d_true[-1] > _at(r, "d_true_m", t_abort)
    else:
        # it gets away: at the limit the ahead thrust (0.61 m/s) gains about 0.1 m/s on the sea
        assert np.nanmax(d_true[after]) > _at(r, "d_true_m", t_abort) + 0.5
    _ends_at_the_surface_bow_away(r)
