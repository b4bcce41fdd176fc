"""``netpen export RUN [--format mcap] [--out FILE]``: a run folder in another tool's format.

Registered in :mod:`netpen.cli` with ``app.command()(export)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from netpen.export import FORMATS

__all__ = ["export"]

EXIT_BAD_INPUT = 2


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(EXIT_BAD_INPUT)


def export(
    run: Annotated[Path, typer.Argument(help="Run folder (netpen run/inspect --out DIR).")],
    format: Annotated[str, typer.Option("--format", "-f", help="Output format: mcap (Foxglove).")] = "mcap",
    out: Annotated[Path | None, typer.Option("--out", "-o", help="File to write [RUN/log.mcap].")] = None,
) -> None:
    """Export a run's log, net and events for other viewers (mcap: opens in Foxglove).

    Parameters
    ----------
    run : pathlib.Path
        The run folder; it must hold log.parquet (or a killed run's log.arrows) and scenario.toml.
    format : str
        Output format; one of ``netpen.export.FORMATS`` ("mcap").
    out : pathlib.Path, optional
        The file to write; default ``RUN/log.mcap``.
    """
    from netpen._extras import require
    from netpen.sim.log import PARQUET_NAME, STREAM_NAME

    # first: without the library nothing else about the command matters
    require("mcap", "netpen export", "export")
    fmt = format.strip().lower()
    if fmt not in FORMATS:
        _fail(f"unknown format {format!r}; choose one of: {', '.join(FORMATS)}")
    if not run.is_dir():
        _fail(f"{run} is not a folder")
    if not ((run / PARQUET_NAME).exists() or (run / STREAM_NAME).exists()):
        _fail(f"{run} has no {PARQUET_NAME} (not a run folder?)")
    if not (run / "scenario.toml").exists():
        _fail(f"{run} has no scenario.toml")
    from netpen.export.mcap_export import export_mcap

    path = export_mcap(run, out)
    typer.echo(str(path))
