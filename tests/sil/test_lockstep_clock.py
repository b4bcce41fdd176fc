"""The lock-step clock's protocol on its own: two handles on one file (the world's, the
brain's), a world played by a thread, a brain process that dies."""

from __future__ import annotations

import math
import subprocess
import sys
import threading

import pytest

from netpen.devices.clock import LockstepClock, LockstepTimeoutError

DT, PERIOD = 0.01, 0.1


def _world(clock: LockstepClock, until_s: float, stop: threading.Event) -> list[float]:
    """Steps of DT as the clock allows; the steps processed."""
    done, k = [], 0
    while not stop.is_set() and k * DT <= until_s + 1e-9:
        if clock.attach_requested():
            clock.world_attach(math.ceil(k * DT / PERIOD - 1e-9) * PERIOD)
        if k * DT > clock.world_limit_s() + 1e-9:
            stop.wait(0.0005)
            continue
        done.append(k * DT)
        k += 1
        clock.world_published(k * DT)
    return done


def test_the_world_waits_for_the_brain_and_a_hold(tmp_path):
    world = LockstepClock.create(tmp_path / "clock")
    world.hold_world_at(-1.0)  # stand still until the brain is there (as sil does)
    brain = LockstepClock.open(tmp_path / "clock")
    stop = threading.Event()
    steps: list[float] = []
    thread = threading.Thread(target=lambda: steps.extend(_world(world, 2.0, stop)), daemon=True)
    thread.start()
    try:
        first = brain.attach(PERIOD, timeout_s=10.0)  # answered while the world stands
        assert first == 0.0 and world.world_limit_s() == -1.0
        world.hold_world_at(math.inf)
        for k in range(5):
            t = first + k * PERIOD
            assert brain.wait_world(t, timeout_s=10.0)
            # the world is past t but never past the next tick: its turn ends there
            assert t < world.world_next_s <= t + PERIOD + DT + 1e-9
            brain.serve(t)
        # a third party holds the world at a time; the brain waits there too
        hold_s = first + 7 * PERIOD
        brain.hold_world_at(hold_s)
        for k in range(5, 8):
            brain.wait_world(first + k * PERIOD, timeout_s=10.0)
            brain.serve(first + k * PERIOD)
        assert world.wait_held(timeout_s=10.0) == pytest.approx(hold_s + DT)
        with pytest.raises(LockstepTimeoutError):
            brain.wait_world(first + 8 * PERIOD, timeout_s=0.2)
        brain.hold_world_at(math.inf)
        brain.detach()  # the world runs free to its end
        thread.join(10.0)
        assert steps[-1] == pytest.approx(2.0)
    finally:
        stop.set()
        thread.join(5.0)
        brain.close()
        world.close()


def test_a_dead_brain_is_detached(tmp_path):
    world = LockstepClock.create(tmp_path / "clock")
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait(30.0)
    brain = LockstepClock.open(tmp_path / "clock")
    world.hold_world_at(-1.0)  # the world stands (and answers the attach)
    stop = threading.Event()
    thread = threading.Thread(target=_world, args=(world, 0.5, stop), daemon=True)
    thread.start()
    try:
        brain.attach(PERIOD, timeout_s=10.0, pid=child.pid)  # a brain whose process is gone
        assert world.brain_pid == child.pid
        assert world.brain_gone() and world.brain_pid == 0 and math.isnan(world.first_tick_s)
        assert not world.brain_gone()  # nothing attached any more
    finally:
        stop.set()
        thread.join(5.0)
    with pytest.raises(ValueError, match="not a netpen lock-step clock"):
        (tmp_path / "other").write_bytes(b"x" * 64)
        LockstepClock.open(tmp_path / "other")
