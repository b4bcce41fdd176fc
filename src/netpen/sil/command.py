"""``netpen sil [SCENARIO]``: the world served as devices on loopback until Ctrl-C or ``--duration-s``.

Registered in :mod:`netpen.cli` with ``app.command()(sil)``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Annotated

import typer

from netpen.devices.clock import LockstepClock
from netpen.scenario import ScenarioError, default_scenario, load_scenario
from netpen.sil.server import (
    DVL_CHOICES,
    NORTEK_FORMATS,
    WORLD_STARTS,
    EndpointSpec,
    RemoteBindError,
    SilEndpoints,
    SilServer,
)

__all__ = ["sil"]

EXIT_BAD_INPUT = 2
EXIT_RUNTIME = 1
STATUS_EVERY_S = 5.0  # real seconds between status lines
LABELS = {  # name, scheme for the ready lines
    "a50": ("A50 JSON", "tcp"),
    "nortek": ("DVL1000", "tcp"),
    "mavlink": ("MAVLink", "udp"),
}


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _status_line(server: SilServer) -> str:
    s = server.status()
    clients = f"a50 {s.a50_clients}" if server.serve_a50 else ""
    if server.serve_nortek:
        clients = (clients + ", " if clients else "") + f"dvl1000 {s.nortek_clients}"
    bad = sum(s.malformed.values())
    if s.waiting == "arm":
        world = "world waiting for the vehicle to arm; --start now to run at once"
    elif s.waiting == "brain":
        world = "world waiting for the brain (netpen live --lockstep)"
    else:
        world = f"rate x{s.achieved_rate:.2f}"
    return (
        f"t {s.t_s:8.1f} s  {'ARMED' if s.armed else 'disarmed'}  {s.mode:<9} depth {s.depth_m:6.2f} m  "
        f"DVL clients: {clients}  {world}  rejected {bad}"
    )


def _event_line(event: dict) -> str:
    """One line for one of the world's events (:meth:`SilServer.events`)."""
    kind, t = event["event"], event["t_s"]
    if kind == "start":
        why = {"arm": "the vehicle armed", "brain": "the brain's first tick", "now": "--start now"}
        return (
            f"event t {t:.1f} s: world started ({why.get(event['trigger'], event['trigger'])}; "
            f"waited {event['waited_real_s']:.1f} real s)"
        )
    place = f"at north {event['north_m']:.2f} east {event['east_m']:.2f} down {event['down_m']:.2f} m"
    if kind == "contact":
        speed = event["approach_mps"]
        closing = f", closing at {speed:.2f} m/s" if speed is not None else ""
        return (
            f"event t {t:.1f} s: CONTACT with the {event['surface']} {place} "
            f"(clearance {event['clearance_m']:.2f} m{closing})"
        )
    if kind == "through_net":
        clearance = f"clearance {event['clearance_m']:.2f} m"
        return f"event t {t:.1f} s: THROUGH the {event['surface']} {place} ({clearance})"
    if kind == "surfaced":
        rise = event["rise_mps"]
        rising = f" (rising at {rise:.2f} m/s)" if rise is not None else ""
        return f"event t {t:.1f} s: SURFACED {place}{rising}"
    return f"event t {t:.1f} s: {kind}"


def sil(
    scenario: Annotated[
        Path | None, typer.Argument(help="Scenario TOML; the built-in default if omitted.")
    ] = None,
    rate: Annotated[
        float, typer.Option(help="Simulated seconds per real second (4 = four times faster).")
    ] = 1.0,
    dvl: Annotated[str, typer.Option(help="DVL protocol(s) to serve: waterlinked, nortek or both.")] = (
        "waterlinked"
    ),
    a50_port: Annotated[
        int, typer.Option(help="TCP port of the A50 JSON stream (0: any free port).")
    ] = 16171,
    nortek_port: Annotated[int, typer.Option(help="TCP port of the DVL1000 data stream (0: any).")] = 9002,
    mavlink_port: Annotated[
        int, typer.Option(help="UDP port of the vehicle's MAVLink server (0: any).")
    ] = 14550,
    bind: Annotated[str, typer.Option(help="Address every endpoint binds.")] = "127.0.0.1",
    duration_s: Annotated[
        float | None, typer.Option("--duration-s", help="Stop after this much simulated time [Ctrl-C].")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write the truth log (Parquet) to this file.")
    ] = None,
    nortek_format: Annotated[
        str, typer.Option(help="What the DVL1000 endpoint sends: df21, pnorbt7 or both.")
    ] = "df21",
    allow_remote: Annotated[
        bool, typer.Option("--allow-remote", help="Permit a --bind address other than loopback.")
    ] = False,
    token: Annotated[
        str | None,
        typer.Option(
            envvar="NETPEN_SIL_TOKEN",
            help="With a non-loopback --bind: remote GCSs must sign MAVLink 2 with sha256(token).",
        ),
    ] = None,
    js_gain: Annotated[
        float, typer.Option(help="The simulated ArduSub's JS_GAIN (ArduSub's default 0.5).")
    ] = 0.5,
    lockstep: Annotated[
        Path | None,
        typer.Option(
            help="Create this lock-step clock file: the world waits for the brain of "
            "netpen live --lockstep FILE (--rate: at most that fast) [wall clock]."
        ),
    ] = None,
    start: Annotated[
        str,
        typer.Option(
            help="When the world's clock starts: arm (at the vehicle's first arming; until then "
            "it stands at t = 0) or now."
        ),
    ] = "arm",
) -> None:
    """Serve a scenario's world as an A50/DVL1000 and an ArduSub vehicle on loopback, in scaled real time.

    Prints the endpoints and a status line every ``STATUS_EVERY_S`` real seconds; runs until
    Ctrl-C or ``duration_s`` of simulated time. Exits with code 2 on bad input, 1 when it
    cannot listen or the physics stopped.

    Parameters
    ----------
    scenario : pathlib.Path or None
        Scenario TOML; the built-in default if None.
    rate : float
        Simulated seconds per real second (positive).
    dvl : {"waterlinked", "nortek", "both"}
        DVL protocol(s) to serve.
    a50_port : int
        TCP port of the A50 JSON stream (0: any free port).
    nortek_port : int
        TCP port of the DVL1000 data stream (0: any).
    mavlink_port : int
        UDP port of the vehicle's MAVLink server (0: any).
    bind : str
        Address every endpoint binds.
    duration_s : float or None
        Stop after this much simulated time, s; None: until Ctrl-C.
    out : pathlib.Path or None
        Write the truth log (Parquet) to this file.
    nortek_format : {"df21", "pnorbt7", "both"}
        What the DVL1000 endpoint sends.
    allow_remote : bool
        Permit a ``bind`` address other than loopback.
    token : str or None
        With a non-loopback ``bind``: remote GCSs must sign MAVLink 2 with sha256(token)
        (environment variable ``NETPEN_SIL_TOKEN``).
    js_gain : float
        The simulated ArduSub's ``JS_GAIN``, in (0, 1] (``netpen live --js-gain`` must match it).
    lockstep : pathlib.Path or None
        Create this :class:`~netpen.devices.clock.LockstepClock` file and advance in lock-step
        with the brain that attaches to it (``netpen live --lockstep FILE``); ``rate`` is then
        the fastest pace. None: the wall clock at ``rate``.
    start : {"arm", "now"}
        When the world's clock starts: at the vehicle's first arming (the world stands at
        t = 0 until then, its devices answering), or at once. In lock-step the brain's first
        tick starts it either way.
    """
    try:
        s = load_scenario(scenario) if scenario is not None else default_scenario()
    except ScenarioError as exc:
        _fail(str(exc))
    if not (math.isfinite(rate) and rate > 0):
        _fail(f"--rate: must be a positive number, got {rate}")
    if dvl not in DVL_CHOICES:
        _fail(f"--dvl: {dvl!r} is not one of {', '.join(DVL_CHOICES)}")
    if nortek_format not in NORTEK_FORMATS:
        _fail(f"--nortek-format: {nortek_format!r} is not one of {', '.join(NORTEK_FORMATS)}")
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        _fail(f"--duration-s: must be positive, got {duration_s}")
    if not (math.isfinite(js_gain) and 0.0 < js_gain <= 1.0):
        _fail(f"--js-gain: must be in (0, 1], got {js_gain}")
    if start not in WORLD_STARTS:
        _fail(f"--start: {start!r} is not one of {', '.join(WORLD_STARTS)}")
    for name, port in (
        ("--a50-port", a50_port),
        ("--nortek-port", nortek_port),
        ("--mavlink-port", mavlink_port),
    ):
        if not 0 <= port <= 65535:
            _fail(f"{name}: {port} is not a port number")
    clock = None
    if lockstep is not None:
        try:
            clock = LockstepClock.create(lockstep)
        except OSError as exc:
            _fail(f"--lockstep: cannot create {lockstep}: {exc}")
    endpoints = SilEndpoints(
        EndpointSpec(bind, a50_port), EndpointSpec(bind, nortek_port), EndpointSpec(bind, mavlink_port)
    )
    try:
        server = SilServer(
            s,
            rate,
            endpoints,
            dvl=dvl,
            nortek_format=nortek_format,
            truth_log=out,
            allow_remote=allow_remote,
            remote_token=token,
            js_gain=js_gain,
            duration_s=duration_s,
            lockstep=clock,
            world_start=start,
        )
    except RemoteBindError as exc:
        _fail(f"--bind: {exc}")
    except OSError as exc:
        _fail(f"cannot listen: {exc}", EXIT_RUNTIME)
    try:
        for name, spec in server.endpoints.items():
            label, scheme = LABELS[name]
            typer.echo(f"{label:<10}{spec.url(scheme)}")
        a = server.authority_n
        pace = f" at most, in lock-step through {lockstep}" if lockstep is not None else ""
        typer.echo(
            f"ready: {s.name} at x{rate:g} real time{pace} ({server.mixer.source} mixer, "
            f"JS_GAIN {js_gain:g}, "
            f"authority X {a[0]:.1f} N, Y {a[1]:.1f} N, Z {a[2]:.1f} N, N {a[3]:.1f} N m); Ctrl-C stops"
        )
        typer.echo(_status_line(server))
        next_status = time.monotonic() + STATUS_EVERY_S
        n_events = 0
        while True:  # bounded by duration_s or Ctrl-C
            done = server.finished.wait(0.1)
            for event in server.events(n_events):
                typer.echo(_event_line(event))
                n_events += 1
            if done:
                break
            if time.monotonic() >= next_status:
                typer.echo(_status_line(server))
                next_status += STATUS_EVERY_S
    except KeyboardInterrupt:
        typer.echo("stopping")
    finally:
        table = server.close()
    typer.echo(_status_line(server))
    if out is not None:
        typer.echo(f"truth log: {out} ({table.num_rows} rows)")
        if server.events_path is not None and server.events_path.is_file():
            typer.echo(f"events: {server.events_path} ({len(server.events())})")
    if server.error is not None:
        _fail(f"physics stopped: {server.error!r}", EXIT_RUNTIME)
