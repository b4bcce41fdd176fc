"""Thruster failures: the brain re-allocates without every thruster its ESC telemetry reports
failed, whichever and however many, on the compiled tick and the python brain alike."""

import numpy as np
import pytest

import netpen
from netpen.brain.allocation import ThrustAllocator, allocators_by_failure, failed_thrusters
from netpen.brain.mission_events import EVENT_DTYPE
from netpen.brain.references import REF_SIZE
from netpen.brain.telemetry import TELEMETRY_KEYS
from netpen.brain.tick import brain_tick
from netpen.messages import ThrusterStatusMessage
from netpen.sim.build import build_brain, build_world


def test_a_failure_mask_names_its_thrusters():
    assert failed_thrusters(0) == ()
    assert failed_thrusters(6) == (1, 2)
    assert failed_thrusters(0b100101) == (0, 2, 5)


def test_there_is_an_allocator_for_every_set_of_failed_thrusters():
    thrusters = build_brain(netpen.default_scenario()).config.vehicle.thrusters
    table = allocators_by_failure(thrusters)
    assert len(table) == 1 << thrusters.count
    for mask in (0, 1, 6, 0b110000, (1 << thrusters.count) - 1):
        reference = ThrustAllocator(thrusters, failed=failed_thrusters(mask))
        np.testing.assert_array_equal(table[mask].B_pinv, reference.B_pinv)
        for i in failed_thrusters(mask):
            assert not table[mask].B_pinv[i].any()  # a failed thruster gets no thrust


def _flown_brain(seconds: float):
    """The default brain after ``seconds`` of the default scenario (the world's messages in)."""
    scenario = netpen.default_scenario()
    world, brain = build_world(scenario), build_brain(scenario)
    dt = brain.dt_s
    for k in range(int(round(seconds / dt))):
        t = k * dt
        for msg in (world.sample_attitude(t), world.sample_depth(t), world.sample_dvl(t)):
            brain.handle(msg)
        world.command(brain.step(t).command.normalized)
        world.advance(dt, 1)
    return world, brain, seconds


@pytest.mark.parametrize("failed", [(1,), (1, 2), (0, 3)], ids=lambda f: "failed " + "+".join(map(str, f)))
def test_the_compiled_tick_and_the_python_brain_drop_the_same_thrusters(failed):
    world, brain, t = _flown_brain(5.0)
    n = world.thrust_n().shape[0]
    ok = np.ones(n, bool)
    ok[list(failed)] = False
    brain.handle(ThrusterStatusMessage(t, ok))
    r = brain.records()
    refs, tau, achieved = np.empty(REF_SIZE), np.empty(4), np.empty(4)
    forces, commands, tel = np.empty(n), np.empty(n), np.empty(len(TELEMETRY_KEYS))
    events = np.zeros(64, EVENT_DTYPE)
    brain_tick(brain.setup(), t, r.F, r.R, r.N, r.B, r.C, r.M, r.laws_state, r.los_state, r.mission,
               r.current, r.sea, events, 0, refs, tau, forces, commands, achieved, tel)  # fmt: skip
    python = brain.step(t).command.normalized
    assert commands.any()
    for i in failed:
        assert commands[i] == 0.0 and python[i] == 0.0
    np.testing.assert_allclose(commands, python, atol=1e-12)
