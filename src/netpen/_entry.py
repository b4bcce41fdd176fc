"""The ``netpen`` command's entry point: signal handlers first, then the command line.

Importing the command line loads the scenario schema and its libraries (about a second). A
SIGINT or SIGTERM in that second is noted, not raised in the middle of an import, and ends the
command with the signal's exit code and one line, before anything is written. Each command then
installs its own handling (a run stops between steps and closes its log).
"""

from __future__ import annotations

import sys

from netpen.sim.stop import stop_on_signals


def main() -> None:
    """Run the ``netpen`` command line."""
    with stop_on_signals() as stop:
        from netpen.cli import app
    if stop:
        sys.stderr.write(f"netpen: {stop.name} while starting; nothing was written\n")
        sys.exit(stop.exit_code)
    app()
