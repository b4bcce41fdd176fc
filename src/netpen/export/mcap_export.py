"""A run folder as MCAP for Foxglove: ``netpen export RUN --format mcap``.

Every message is JSON (message encoding ``json``) described by a JSON Schema (schema encoding
``jsonschema``), the way Foxglove publishes its well-known schemas, so Foxglove opens the file
with no extension installed. Channels:

==========================  ===========================  ==========================================
topic                       schema                       messages
==========================  ===========================  ==========================================
``/tf``                     ``foxglove.FrameTransform``  one per log row: ``world`` -> ``base_link``
``/netpen/pose``            ``foxglove.PoseInFrame``     one per log row: the vehicle in ``world``
``/netpen/dvl_beams``       ``foxglove.SceneUpdate``     one per log row: the valid beams, DVL to hit
``/netpen/net``             ``foxglove.SceneUpdate``     once, at the first row: the net's outline
``/netpen/telemetry``       ``netpen.Telemetry``         one per log row: every log column
``/netpen/events``          ``foxglove.Log``             one per line of events.jsonl (if present)
==========================  ===========================  ==========================================

Frames. Foxglove's 3D panel is right-handed and z-up, so the export converts netpen's frames
(:mod:`netpen.frames`: {n} North-East-Down, {b} x forward, y starboard, z down):

- ``world`` is East-North-Up (ENU) with the origin of {n}: (x, y, z) = (east, north, -down), m.
- ``base_link`` is the body frame as Forward-Left-Up (FLU), origin at the CO:
  (x, y, z) = (forward, port, up).

The orientation is R_world_base = A @ R_nb @ B with A = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
(ENU from NED) and B = diag(1, -1, -1) (FRD from FLU), R_nb from
:func:`netpen.frames.rotation_from_euler`; level at zero roll and pitch the vehicle is upright
(its z axis up) and a netpen yaw psi (clockwise from north) is the ENU heading pi/2 - psi.
Quaternions are (x, y, z, w), w >= 0 (:func:`quaternion_xyzw_from_rotation`). The net and the
beams are drawn in ``world``; the beams start at the DVL (``p_dvl_b_m`` of the simulated vehicle)
and end at the hit, slant range along the unit beam of :class:`netpen.dvl_geometry.DvlGeometry`.

Time. The epoch is the run's start: a row's ``t_s`` (and an event's ``t_s``) is written as
``log_time`` = ``publish_time`` = round(t_s * 1e9) ns and as the messages' ``timestamp``
{sec, nsec}, so Foxglove shows the run as starting on 1970-01-01T00:00:00Z.

Telemetry. ``/netpen/telemetry`` carries every numeric log column as a number property (NaN and
inf as null: JSON has neither) and the text columns (``phase``, ``nav_status``) as strings, so a
Plot panel charts any series as ``/netpen/telemetry.d_est_m``.

The schema field names and layouts follow github.com/foxglove/schemas (schemas/jsonschema:
PoseInFrame, FrameTransform, SceneUpdate, LinePrimitive, Log); only the fields used here are
declared.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from netpen.frames import rotation_from_euler

MCAP_NAME = "log.mcap"
WORLD_FRAME = "world"  # ENU
BODY_FRAME = "base_link"  # FLU
TELEMETRY_SCHEMA = "netpen.Telemetry"

TOPIC_TF = "/tf"
TOPIC_POSE = "/netpen/pose"
TOPIC_BEAMS = "/netpen/dvl_beams"
TOPIC_NET = "/netpen/net"
TOPIC_TELEMETRY = "/netpen/telemetry"
TOPIC_EVENTS = "/netpen/events"

ENU_FROM_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])

LOG_INFO, LOG_WARNING = 2, 3  # foxglove.LogLevel
LINE_STRIP, LINE_LIST = 0, 2  # foxglove.LineType
BEAM_COLOR = {"r": 1.0, "g": 0.55, "b": 0.0, "a": 1.0}
NET_COLOR = {"r": 0.2, "g": 0.6, "b": 1.0, "a": 1.0}
BEAM_HIT_SIZE_M = 0.08  # edge of the cube drawn at each beam hit
NET_RISERS = 24  # vertical lines drawn between the surface outline and the wall foot


# -- JSON Schemas (field names and layout of github.com/foxglove/schemas) ---------------------


def _num() -> dict:
    return {"type": "number"}


def _xyz(title: str) -> dict:
    return {"title": title, "type": "object", "properties": {k: _num() for k in "xyz"}}


def _time() -> dict:
    return {
        "type": "object",
        "title": "time",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
    }


def _quaternion() -> dict:
    return {"title": "foxglove.Quaternion", "type": "object", "properties": {k: _num() for k in "xyzw"}}


def _pose() -> dict:
    return {
        "title": "foxglove.Pose",
        "type": "object",
        "properties": {"position": _xyz("foxglove.Vector3"), "orientation": _quaternion()},
    }


def _color() -> dict:
    return {"title": "foxglove.Color", "type": "object", "properties": {k: _num() for k in "rgba"}}


def _enum(title: str, names: tuple[str, ...]) -> dict:
    return {"title": title, "oneOf": [{"title": n, "const": i} for i, n in enumerate(names)]}


def _array(items: dict) -> dict:
    return {"type": "array", "items": items}


def _line_primitive() -> dict:
    return {
        "title": "foxglove.LinePrimitive",
        "type": "object",
        "properties": {
            "type": _enum("foxglove.LineType", ("LINE_STRIP", "LINE_LOOP", "LINE_LIST")),
            "pose": _pose(),
            "thickness": _num(),
            "scale_invariant": {"type": "boolean"},
            "points": _array(_xyz("foxglove.Point3")),
            "color": _color(),
            "colors": _array(_color()),
            "indices": _array({"type": "integer", "minimum": 0}),
        },
    }


def _scene_update_schema() -> dict:
    arrow = {
        "title": "foxglove.ArrowPrimitive",
        "type": "object",
        "properties": {
            "pose": _pose(),
            **{k: _num() for k in ("shaft_length", "shaft_diameter", "head_length", "head_diameter")},
            "color": _color(),
        },
    }
    cube = {
        "title": "foxglove.CubePrimitive",
        "type": "object",
        "properties": {"pose": _pose(), "size": _xyz("foxglove.Vector3"), "color": _color()},
    }
    duration = {
        "type": "object",
        "title": "duration",
        "properties": {
            "sec": {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
    }
    key_value = {
        "title": "foxglove.KeyValuePair",
        "type": "object",
        "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
    }
    entity = {
        "title": "foxglove.SceneEntity",
        "type": "object",
        "properties": {
            "timestamp": _time(),
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": duration,
            "frame_locked": {"type": "boolean"},
            "metadata": _array(key_value),
            "arrows": _array(arrow),
            "cubes": _array(cube),
            "lines": _array(_line_primitive()),
        },
    }
    deletion = {
        "title": "foxglove.SceneEntityDeletion",
        "type": "object",
        "properties": {
            "timestamp": _time(),
            "type": _enum("foxglove.SceneEntityDeletionType", ("MATCHING_ID", "ALL")),
            "id": {"type": "string"},
        },
    }
    return {
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {"deletions": _array(deletion), "entities": _array(entity)},
    }


def _pose_in_frame_schema() -> dict:
    return {
        "title": "foxglove.PoseInFrame",
        "type": "object",
        "properties": {"timestamp": _time(), "frame_id": {"type": "string"}, "pose": _pose()},
    }


def _frame_transform_schema() -> dict:
    return {
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
            "timestamp": _time(),
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": _xyz("foxglove.Vector3"),
            "rotation": _quaternion(),
        },
    }


def _log_schema() -> dict:
    levels = ("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL")
    return {
        "title": "foxglove.Log",
        "type": "object",
        "properties": {
            "timestamp": _time(),
            "level": _enum("foxglove.LogLevel", levels),
            "message": {"type": "string"},
            "name": {"type": "string"},
            "file": {"type": "string"},
            "line": {"type": "integer", "minimum": 0},
        },
    }


def telemetry_schema(numeric_columns, text_columns) -> dict:
    """JSON Schema of ``/netpen/telemetry``: one property per log column.

    Parameters
    ----------
    numeric_columns : iterable of str
        Float columns of the log; each a number property (null for NaN or inf).
    text_columns : iterable of str
        Text columns of the log (``phase``, ``nav_status``); each a string property.

    Returns
    -------
    dict
        The schema, titled ``netpen.Telemetry``; ``timestamp`` is a Foxglove time.
    """
    properties: dict = {"timestamp": _time()}
    properties.update({c: {"type": ["number", "null"]} for c in numeric_columns})
    properties.update({c: {"type": "string"} for c in text_columns})
    return {"title": TELEMETRY_SCHEMA, "type": "object", "properties": properties}


# -- conversions -------------------------------------------------------------------------------


def quaternion_xyzw_from_rotation(R: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation matrix (Shepperd's method), scalar last, w >= 0.

    Parameters
    ----------
    R : numpy.ndarray, shape (3, 3)
        A proper rotation matrix mapping vectors of the child frame to the parent frame.

    Returns
    -------
    numpy.ndarray, shape (4,)
        (x, y, z, w) with x^2 + y^2 + z^2 + w^2 = 1 and w >= 0, dimensionless.
    """
    R = np.asarray(R, float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def enu_from_ned(p_ned_m) -> np.ndarray:
    """A point or vector of {n} (North-East-Down) in the export's ``world`` frame (ENU).

    Parameters
    ----------
    p_ned_m : array_like, shape (3,) or (k, 3)
        North, east, down, m.

    Returns
    -------
    numpy.ndarray, same shape
        East, north, up, m.
    """
    return np.asarray(p_ned_m, float) @ ENU_FROM_NED.T


def world_rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Orientation of ``base_link`` (FLU) in ``world`` (ENU) for netpen's zyx Euler angles.

    Parameters
    ----------
    roll_rad, pitch_rad, yaw_rad : float
        Roll, pitch and yaw of {b} relative to {n} (:mod:`netpen.frames`), rad.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        R_world_base = ENU_FROM_NED @ R_nb @ FRD_FROM_FLU, mapping FLU vectors to ENU.
    """
    return ENU_FROM_NED @ rotation_from_euler(roll_rad, pitch_rad, yaw_rad) @ FRD_FROM_FLU


def _time_ns(t_s: float) -> int:
    return int(round(float(t_s) * 1e9))


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _xyz_dict(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat_dict(q) -> dict:
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


_IDENTITY_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": _quat_dict((0, 0, 0, 1))}


def _line(kind: int, points_m: np.ndarray, color: dict, thickness_m: float) -> dict:
    return {
        "type": kind,
        "pose": _IDENTITY_POSE,
        "thickness": thickness_m,
        "scale_invariant": False,
        "points": [_xyz_dict(p) for p in points_m],
        "color": color,
        "colors": [],
        "indices": [],
    }


def _entity(t_ns: int, entity_id: str, lines=(), cubes=(), metadata=()) -> dict:
    return {
        "timestamp": _stamp(t_ns),
        "frame_id": WORLD_FRAME,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [{"key": k, "value": v} for k, v in metadata],
        "arrows": [],
        "cubes": list(cubes),
        "lines": list(lines),
    }


def net_scene(net, t_ns: int) -> dict:
    """The net as a ``foxglove.SceneUpdate``: surface outline, wall foot and risers, in ``world``.

    Parameters
    ----------
    net : netpen.world.nets.Net
        The run's net (:func:`netpen.sim.build.build_net`).
    t_ns : int
        Timestamp of the entity, ns from the run's start.

    Returns
    -------
    dict
        One entity ``net``: a line strip at the surface, one at the wall foot (when the wall has
        a finite depth) and a line list of vertical risers between them (and to a cone's tip).
    """
    ne = np.asarray(net.outline.sample(), float)
    if net.outline.closed and len(ne) and not np.allclose(ne[0], ne[-1]):
        ne = np.vstack([ne, ne[:1]])
    surface = enu_from_ned(np.column_stack([ne, np.zeros(len(ne))]))
    lines = [_line(LINE_STRIP, surface, NET_COLOR, 0.05)]
    depth_m = float(net.wall_depth_m)
    if math.isfinite(depth_m):
        foot = enu_from_ned(np.column_stack([ne, np.full(len(ne), depth_m)]))
        lines.append(_line(LINE_STRIP, foot, NET_COLOR, 0.05))
        picks = np.unique(np.linspace(0, len(ne) - 1, NET_RISERS, dtype=int))
        segments = [p for i in picks for p in (surface[i], foot[i])]
        if net.bottom == "cone" and net.center_ne is not None and math.isfinite(net.bottom_depth_m):
            c = net.center_ne
            tip = enu_from_ned([c[0], c[1], net.bottom_depth_m])
            segments += [p for i in picks for p in (foot[i], tip)]
        lines.append(_line(LINE_LIST, np.array(segments), NET_COLOR, 0.02))
    meta = (("kind", str(net.kind)), ("wall_depth_m", repr(depth_m)))
    return {"deletions": [], "entities": [_entity(t_ns, "net", lines=lines, metadata=meta)]}


def beams_scene(t_ns: int, origin_enu_m: np.ndarray, hits_enu_m: np.ndarray) -> dict:
    """The valid DVL beams of one tick as a ``foxglove.SceneUpdate`` in ``world``.

    Parameters
    ----------
    t_ns : int
        Timestamp of the entity, ns from the run's start.
    origin_enu_m : numpy.ndarray, shape (3,)
        The DVL's position in ``world``, m.
    hits_enu_m : numpy.ndarray, shape (k, 3)
        The hit of each valid beam in ``world``, m (k = 0 ... 4).

    Returns
    -------
    dict
        One entity ``dvl_beams`` (replacing the previous tick's): a line list DVL -> hit per valid
        beam and a small cube at each hit.
    """
    segments = [p for hit in hits_enu_m for p in (origin_enu_m, hit)]
    line = _line(LINE_LIST, np.array(segments).reshape(-1, 3), BEAM_COLOR, 0.02)
    size = {"x": BEAM_HIT_SIZE_M, "y": BEAM_HIT_SIZE_M, "z": BEAM_HIT_SIZE_M}
    cubes = [
        {"pose": {**_IDENTITY_POSE, "position": _xyz_dict(h)}, "size": size, "color": BEAM_COLOR}
        for h in hits_enu_m
    ]
    return {"deletions": [], "entities": [_entity(t_ns, "dvl_beams", lines=[line], cubes=cubes)]}


def _read_events(run_dir: Path) -> list[dict] | None:
    path = run_dir / "events.jsonl"
    if not path.exists():
        return None
    events = [
        {**json.loads(text), "line": number}
        for number, text in enumerate(path.read_text().splitlines(), start=1)
        if text.strip()
    ]
    return sorted(events, key=lambda e: float(e["t_s"]))  # stable: ties keep the file's order


def event_log(event: dict) -> dict:
    """A mission event (a line of events.jsonl) as a ``foxglove.Log`` message.

    Parameters
    ----------
    event : dict
        ``t_s``, ``from_phase``, ``to_phase``, ``reason``, ``code``, ``args``; optionally
        ``line``, its line number in events.jsonl.

    Returns
    -------
    dict
        Level WARNING for a transition into ``abort``/``aborted``, INFO otherwise; the message
        ``"from -> to: reason (code N)"``; name ``netpen.mission``; file ``events.jsonl`` and
        the event's line in it (0 when not given).
    """
    t_ns = _time_ns(event["t_s"])
    to_phase = str(event.get("to_phase", ""))
    level = LOG_WARNING if to_phase in ("abort", "aborted") else LOG_INFO
    message = (
        f"{event.get('from_phase', '')} -> {to_phase}: {event.get('reason', '')} (code {event.get('code')})"
    )
    return {
        "timestamp": _stamp(t_ns),
        "level": level,
        "message": message,
        "name": "netpen.mission",
        "file": "events.jsonl",
        "line": int(event.get("line", 0)),
    }


def _finite_or_none(x: float):
    return x if math.isfinite(x) else None


def _dumps(obj: dict) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def _rows(table, numeric: list[str], text: list[str]) -> Iterator[dict]:
    cols = {c: table.column(c).to_numpy(zero_copy_only=False) for c in numeric}
    texts = {c: table.column(c).to_pylist() for c in text}
    for i in range(table.num_rows):
        row = {c: float(cols[c][i]) for c in numeric}
        row.update({c: ("" if texts[c][i] is None else str(texts[c][i])) for c in text})
        yield row


def export_mcap(run_dir: str | Path, out_path: str | Path | None = None) -> Path:
    """Write a run folder's log, net and events as an MCAP file Foxglove opens directly.

    Parameters
    ----------
    run_dir : str or pathlib.Path
        A run folder (``netpen run --out DIR`` or ``netpen inspect --out DIR``) with a log and
        ``scenario.toml``; ``events.jsonl`` is exported when present.
    out_path : str or pathlib.Path, optional
        The MCAP file to write; default ``RUN_DIR/log.mcap``.

    Returns
    -------
    pathlib.Path
        The file written. Channels, frames and time base: this module's docstring.

    Raises
    ------
    FileNotFoundError
        When the folder has no log (log.parquet or log.arrows) or no scenario.toml.
    """
    import pyarrow as pa

    from netpen._extras import require

    Writer = require("mcap.writer", "export to MCAP (netpen.export)", "export").Writer

    from netpen.scenario import load_scenario
    from netpen.sim.build import build_net, dvl_geometry, world_vehicle
    from netpen.sim.log import PARQUET_NAME, STREAM_NAME, read_log

    run_dir = Path(run_dir)
    if not ((run_dir / PARQUET_NAME).exists() or (run_dir / STREAM_NAME).exists()):
        raise FileNotFoundError(f"{run_dir} has no {PARQUET_NAME} (not a run folder?)")
    scenario_path = run_dir / "scenario.toml"
    if not scenario_path.exists():
        raise FileNotFoundError(f"{run_dir} has no scenario.toml")
    out_path = Path(out_path) if out_path is not None else run_dir / MCAP_NAME

    table = read_log(run_dir)
    scenario = load_scenario(scenario_path)
    net = build_net(scenario)
    geometry = dvl_geometry(scenario, world_vehicle(scenario))
    unit_beams_b = geometry.unit_beams_d()  # {d} is aligned with {b}
    p_dvl_b_m = np.asarray(geometry.p_dvl_b_m, float)
    events = _read_events(run_dir)

    numeric = [f.name for f in table.schema if pa.types.is_floating(f.type) or pa.types.is_integer(f.type)]
    text = [f.name for f in table.schema if f.name not in numeric]
    range_columns = [f"range_{j}_m" for j in range(1, 5)]

    out_path.parent.mkdir(parents=True, exist_ok=True)
    with open(out_path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="netpen")
        schemas = {
            "foxglove.FrameTransform": _frame_transform_schema(),
            "foxglove.PoseInFrame": _pose_in_frame_schema(),
            "foxglove.SceneUpdate": _scene_update_schema(),
            "foxglove.Log": _log_schema(),
            TELEMETRY_SCHEMA: telemetry_schema(numeric, text),
        }
        schema_ids = {
            name: writer.register_schema(name=name, encoding="jsonschema", data=_dumps(s))
            for name, s in schemas.items()
        }
        topics = [
            (TOPIC_TF, "foxglove.FrameTransform"),
            (TOPIC_POSE, "foxglove.PoseInFrame"),
            (TOPIC_BEAMS, "foxglove.SceneUpdate"),
            (TOPIC_NET, "foxglove.SceneUpdate"),
            (TOPIC_TELEMETRY, TELEMETRY_SCHEMA),
        ]
        if events is not None:
            topics.append((TOPIC_EVENTS, "foxglove.Log"))
        channel = {
            topic: writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_ids[s])
            for topic, s in topics
        }
        sequence = dict.fromkeys(channel, 0)

        def publish(topic: str, t_ns: int, message: dict) -> None:
            writer.add_message(
                channel_id=channel[topic],
                log_time=t_ns,
                publish_time=t_ns,
                data=_dumps(message),
                sequence=sequence[topic],
            )
            sequence[topic] += 1

        writer.add_metadata(
            "netpen",
            {
                "run_dir": str(run_dir.resolve()),
                "epoch": "log_time 0 = the run's start (t_s = 0)",
                "world_frame": f"{WORLD_FRAME}: ENU (x east, y north, z up), origin of netpen's NED {{n}}",
                "body_frame": f"{BODY_FRAME}: FLU (x forward, y port, z up), origin at the CO",
            },
        )

        pending = list(events or [])
        net_written = False
        for row in _rows(table, numeric, text):
            t_ns = _time_ns(row["t_s"])
            while pending and _time_ns(pending[0]["t_s"]) < t_ns:
                event = pending.pop(0)
                publish(TOPIC_EVENTS, _time_ns(event["t_s"]), event_log(event))
            if not net_written:
                publish(TOPIC_NET, t_ns, net_scene(net, t_ns))
                net_written = True

            p_ned_m = np.array([row["north_m"], row["east_m"], row["down_m"]])
            R_nb = rotation_from_euler(row["roll_rad"], row["pitch_rad"], row["yaw_rad"])
            q = quaternion_xyzw_from_rotation(
                world_rotation_from_euler(row["roll_rad"], row["pitch_rad"], row["yaw_rad"])
            )
            position = _xyz_dict(enu_from_ned(p_ned_m))
            stamp = _stamp(t_ns)
            publish(
                TOPIC_TF,
                t_ns,
                {
                    "timestamp": stamp,
                    "parent_frame_id": WORLD_FRAME,
                    "child_frame_id": BODY_FRAME,
                    "translation": position,
                    "rotation": _quat_dict(q),
                },
            )
            publish(
                TOPIC_POSE,
                t_ns,
                {
                    "timestamp": stamp,
                    "frame_id": WORLD_FRAME,
                    "pose": {"position": position, "orientation": _quat_dict(q)},
                },
            )
            ranges_m = np.array([row.get(c, math.nan) for c in range_columns])
            valid = np.isfinite(ranges_m)
            origin_ned_m = p_ned_m + R_nb @ p_dvl_b_m
            hits_ned_m = origin_ned_m + (ranges_m[valid, None] * unit_beams_b[valid]) @ R_nb.T
            beams = beams_scene(t_ns, enu_from_ned(origin_ned_m), enu_from_ned(hits_ned_m))
            publish(TOPIC_BEAMS, t_ns, beams)

            telemetry = {"timestamp": stamp}
            telemetry.update({c: _finite_or_none(row[c]) for c in numeric})
            telemetry.update({c: row[c] for c in text})
            publish(TOPIC_TELEMETRY, t_ns, telemetry)
        if not net_written:  # an empty log: the net alone
            publish(TOPIC_NET, 0, net_scene(net, 0))
        for event in pending:  # events at or after the last row
            publish(TOPIC_EVENTS, _time_ns(event["t_s"]), event_log(event))
        writer.finish()
    return out_path
