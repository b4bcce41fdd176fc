"""Golden logs: every task and feature of the brain, every logged column, to 1e-9.

The logs in tests/golden are frozen from the reference (python) engine under the locked
dependency set (constraints.txt); a change of behaviour, or a new lock that moves the numbers,
re-freezes them (``python -m tests.golden.freeze``) in the commit that says why. They are never
loosened: 1e-9 is far above the rounding of one run and far below any change of behaviour.

One case is chaotic at the rounding level, and that is a property of its law, not noise in
the test: ``reference_steps_sta`` runs every axis on the super-twisting law (8.25), whose
discontinuous ``sign(s)`` term switches on a sliding variable held at zero, so one rounding
difference flips a switch and the chattering forces differ by tens of newtons at once (the
states stay inside the chattering band). Its golden log holds to 1e-9 only for the same
library builds on the same instruction set, which is what the lock gives;
``test_the_super_twisting_case_is_chaotic_at_the_rounding_level`` shows the sensitivity, so
a failure of that case after a lock update or on another CPU is read for what it is.
"""

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from netpen.sim.runner import simulate
from tests.golden.cases import cases

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
CASES = cases()


def _assert_same_log(now, frozen, name: str, atol: float) -> None:
    assert now.column_names == frozen.column_names, name
    assert now.num_rows == frozen.num_rows, name
    for column in frozen.column_names:
        a = frozen.column(column).to_numpy(zero_copy_only=False)
        b = now.column(column).to_numpy(zero_copy_only=False)
        if a.dtype.kind == "f":
            np.testing.assert_allclose(b, a, rtol=0, atol=atol, equal_nan=True, err_msg=f"{name}: {column}")
        else:
            assert list(b) == list(a), f"{name}: {column}"


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_log_matches_the_golden_log(name):
    frozen = pq.read_table(GOLDEN / f"{name}.parquet")
    now = simulate(CASES[name]).log
    # psi_n_est_rad, the net normal, is psi_d less the heading offset guidance.look_ahead_yaw_deg
    # (turned toward the travel direction): an identity, not only a frozen number
    g = CASES[name].guidance
    offset_rad = math.radians(g.look_ahead_yaw_deg) * (1.0 if g.direction == "starboard" else -1.0)
    psi_n, psi_d = now.column("psi_n_est_rad").to_numpy(), now.column("psi_d_rad").to_numpy()
    assert np.array_equal(np.isnan(psi_n), np.isnan(psi_d)), name
    finite = ~np.isnan(psi_n)
    gap = np.angle(np.exp(1j * (psi_d[finite] - offset_rad - psi_n[finite])))
    assert np.all(np.abs(gap) <= 1e-12), name
    _assert_same_log(now, frozen, name, atol=1e-9)


def test_the_super_twisting_case_is_chaotic_at_the_rounding_level():
    """A start heading one unit in the last place off (rounding, no more) moves the
    super-twisting case's forces by newtons within the first second, while its states stay
    inside the chattering band; the PID case, the same steps on a continuous law, does not."""
    for name, chaotic in (("reference_steps_sta", True), ("reference_steps_pid", False)):
        case = CASES[name]
        roll_deg, pitch_deg, yaw_deg = case.vehicle.euler_deg
        nudged = case.with_changes(
            **{"vehicle.euler_deg": [roll_deg, pitch_deg, math.nextafter(yaw_deg, math.inf)]}
        )
        a, b = simulate(case).log, simulate(nudged).log

        def gap(column, a=a, b=b):
            return float(np.max(np.abs(a.column(column).to_numpy() - b.column(column).to_numpy())))

        force_gap_n = max(gap(f"tau_cmd_{axis}") for axis in ("x_n", "y_n", "z_n"))
        state_gap_m = max(gap(c) for c in ("north_m", "east_m", "down_m"))
        speed_gap_mps = max(gap(c) for c in ("u_mps", "v_mps", "w_mps"))
        if chaotic:
            assert force_gap_n > 1.0, name
            assert state_gap_m < 0.1 and speed_gap_mps < 0.1, (name, state_gap_m, speed_gap_mps)
        else:
            assert force_gap_n < 1e-9 and state_gap_m < 1e-9, (name, force_gap_n, state_gap_m)
