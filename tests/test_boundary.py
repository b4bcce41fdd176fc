"""The brain sees only what a real ROV would see: it never imports the world or the
simulator, and what crosses the boundary carries no truth."""

import ast
import dataclasses
import functools
import inspect
import typing
from pathlib import Path

import numpy as np
import pytest

import netpen
from netpen import messages
from netpen.brain.brain import TELEMETRY_KEYS, TELEMETRY_STRING_KEYS
from netpen.sim.build import build_brain, build_world
from netpen.vehicle_config import load_vehicle_config

SRC = Path(netpen.__file__).parent
FORBIDDEN_FOR_BRAIN = ("netpen.world", "netpen.sim", "netpen.report", "netpen.cli", "netpen.scenario")
SHARED = ("netpen.messages", "netpen.vehicle_config", "netpen.dvl_geometry", "netpen.frames", "netpen._jit")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_brain_never_imports_the_world():
    offenders = {}
    for path in [*(SRC / "brain").rglob("*.py"), *(SRC / "inspection").rglob("*.py")]:
        bad = {m for m in _imports(path) if m.startswith(FORBIDDEN_FOR_BRAIN)}
        if bad:
            offenders[path.name] = bad
    assert not offenders, offenders


def test_what_the_brain_shares_does_not_reach_the_world():
    """Shared modules (messages, configuration, conventions) import no world/sim code."""
    for mod in SHARED:
        path = SRC / (mod.split(".")[1] + ".py")
        bad = {m for m in _imports(path) if m.startswith(FORBIDDEN_FOR_BRAIN)}
        assert not bad, (mod, bad)


# -- what crosses the boundary: every class of netpen.messages ---------------------------------

SENSOR_MESSAGES = typing.get_args(messages.SensorMessage)
MESSAGE_CLASSES = tuple(
    c for _, c in inspect.getmembers(messages, inspect.isclass) if c.__module__ == messages.__name__
)


def _sample(cls):
    """One plausible instance of each message, as a device would deliver it."""
    n_thr = load_vehicle_config("argus-mini").thrusters.count
    return {
        messages.DvlMessage: messages.DvlMessage(
            1.0, np.array([3.1, 3.0, 3.2, 3.1]), np.ones(4, bool), np.array([0.1, 0.0, 0.0]), True,
            np.array([0.2, 0.0, 0.0]), 0.01,
        ),
        messages.DepthMessage: messages.DepthMessage(1.0, 6.0),
        messages.AttitudeMessage: messages.AttitudeMessage(1.0, 0.01, -0.02, 1.5, 0.0, 0.0, 0.01),
        messages.VelocityMessage: messages.VelocityMessage(1.0, np.array([0.2, 0.0, 0.0])),
        messages.PositionMessage: messages.PositionMessage(1.0, 10.0, -3.0),
        messages.ThrusterStatusMessage: messages.ThrusterStatusMessage(1.0, np.ones(n_thr, bool)),
        messages.ThrusterCommand: messages.ThrusterCommand(1.0, np.zeros(n_thr)),
        messages.CameraImage: messages.CameraImage(1.0, np.zeros((54, 96), np.uint8)),
        messages.FindingAlert: messages.FindingAlert(1.0, 1, 0.9, 0.5, 3.0),
        messages.FindingVerdict: messages.FindingVerdict(1.0, 1, True, 3, 0.9, 5, 10),
    }[cls]  # fmt: skip


@functools.cache
def _world_state_names() -> frozenset[str]:
    """Every name of the world's state: its attributes and properties, the plant state and
    the environment's fields, and the log's columns that only the world knows (ground truth,
    the water's motion, the forces and thrusts actually produced)."""
    world = build_world(netpen.default_scenario())
    names = {n.lstrip("_") for n in vars(world)}
    names |= {n for n, v in vars(type(world)).items() if isinstance(v, property)}
    names |= set(world.env._fields)
    names |= {f.name for f in dataclasses.fields(world)}
    columns = set(netpen.simulate(netpen.default_scenario().with_changes(duration_s=0.5)).log.column_names)
    brain_side = set(TELEMETRY_KEYS) | set(TELEMETRY_STRING_KEYS)
    return frozenset(names | (columns - brain_side))


# Names a message shares with the world's state because its sensor measures that quantity
# (with the sensor's errors), and the clock every message is stamped with.
MEASURED = {
    messages.AttitudeMessage: {"roll_rad", "pitch_rad", "yaw_rad", "p_radps", "q_radps", "r_radps"},
    messages.PositionMessage: {"north_m", "east_m"},
}
CLOCK = {"t_s"}


def test_the_boundary_is_six_sensor_messages_the_command_and_the_camera_image():
    """The camera's image goes to the inspection payload (netpen.inspection), not to the brain."""
    assert len(SENSOR_MESSAGES) == 6
    # and the payload's finding alerts and verdicts to the brain (the reaction)
    assert set(MESSAGE_CLASSES) == {
        *SENSOR_MESSAGES, messages.ThrusterCommand, messages.CameraImage, messages.FindingAlert,
        messages.FindingVerdict,
    }  # fmt: skip
    assert messages.CameraImage not in SENSOR_MESSAGES
    assert all(dataclasses.is_dataclass(c) for c in MESSAGE_CLASSES)


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=lambda c: c.__name__)
def test_messages_carry_no_truth(cls):
    truthy = ("true", "truth", "eta", "nu", "psi_star", "d_star")
    world_state = _world_state_names()
    assert {
        "x",
        "eta",
        "nu",
        "d_true_m",
        "psi_true_rad",
        "current_n",
        "water_n_mps",
        "thrust_1_n",
    } <= world_state
    for f in dataclasses.fields(cls):
        assert not any(
            f.name == t or f.name.startswith(t + "_") or f"_{t}_" in f"_{f.name}_" for t in truthy
        ), (
            cls.__name__,
            f.name,
        )
        if f.name in world_state:
            assert f.name in CLOCK | MEASURED.get(cls, set()), (cls.__name__, f.name)


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=lambda c: c.__name__)
def test_messages_are_frozen(cls):
    msg = _sample(cls)
    assert cls.__dataclass_params__.frozen
    for f in dataclasses.fields(cls):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(msg, f.name, getattr(msg, f.name))
    with pytest.raises((dataclasses.FrozenInstanceError, AttributeError, TypeError)):
        msg.d_true_m = 1.0  # nor can truth be attached to one on the way


@pytest.mark.parametrize("cls", SENSOR_MESSAGES, ids=lambda c: c.__name__)
def test_the_brain_handles_every_sensor_message(cls):
    brain = build_brain(netpen.default_scenario())
    brain.handle(_sample(messages.AttitudeMessage))
    brain.handle(_sample(messages.DepthMessage))
    brain.handle(_sample(cls))
    output = brain.step(1.0)
    cmd = output.command
    assert isinstance(cmd, messages.ThrusterCommand)
    assert cmd.normalized.shape == _sample(messages.ThrusterCommand).normalized.shape
    assert np.all(np.isfinite(cmd.normalized)) and np.all(np.abs(cmd.normalized) <= 1.0)
    assert output.telemetry["phase"] != "init"  # attitude and depth arrived: the brain works
    assert output.events == () and not output.done  # net following has no mission


def test_the_brain_refuses_anything_else():
    brain = build_brain(netpen.default_scenario())
    with pytest.raises(TypeError, match="unknown message type"):
        brain.handle(_sample(messages.ThrusterCommand))  # its own output is not a sensor message
    with pytest.raises(TypeError, match="unknown message type"):
        brain.handle(_sample(messages.CameraImage))  # images are the payload's
    with pytest.raises(TypeError, match="unknown message type"):
        brain.handle(build_world(netpen.default_scenario()))


def test_the_compiled_engines_gnc_tick_reads_no_truth():
    """In the fused kernel the plant state is ``x`` (with ``P``, ``E`` the plant and the water,
    ``W`` the world's carried state, ``net`` the world's net, analytic or meshed); the brain's
    functions get only its own records (``F``, the front end's readings, which the sensor
    functions' readings fill, and its own state arrays).
    Ideal sensors make truth and measurement equal at sample times, so a leak would not show in
    the engines' comparison: check every function the brain's side of the kernel reaches."""
    import inspect

    from netpen.brain import frontend, tick
    from netpen.sim import compiled
    from tests.test_single_definition import _reached

    entries = (tick.brain_tick, tick.on_dvl, tick.on_thruster_status, frontend.front_attitude,
               frontend.front_depth, frontend.front_navigation_velocity, frontend.front_position)  # fmt: skip
    assert {compiled.brain_tick, compiled.on_dvl, compiled.on_thruster_status, compiled.front_attitude,
            compiled.front_depth, compiled.front_navigation_velocity,
            compiled.front_position} == set(entries)  # fmt: skip
    brain_side = _reached(entries)
    assert len(brain_side) > 30  # the tick's glue and every law it calls
    world_names = {"x", "P", "E", "W", "net", "net_f", "truth", "outline", "sensors", "world"}
    for fn in entries:  # what the kernel hands the brain: never the world's state, plant, water or net
        params = set(inspect.signature(fn.py_func if hasattr(fn, "py_func") else fn).parameters)
        assert not params & world_names, (fn.__name__, params)
    for py in brain_side:  # and below them nothing can fetch it: brain modules only, no world globals
        assert py.__module__.startswith("netpen.brain") or py.__module__ in (
            "netpen.frames",
            "netpen.dvl_geometry",
        )
        assert not set(py.__code__.co_names) & world_names - {"x"}, py.__name__
        if py.__module__ in ("netpen.brain.tick", "netpen.brain.frontend", "netpen.brain.actuation"):
            assert not set(inspect.signature(py).parameters) & world_names, py.__name__
            assert "x[" not in inspect.getsource(py), py.__name__
