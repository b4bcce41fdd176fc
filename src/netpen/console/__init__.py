"""The operator's console: watch, command and take over a live run from a browser (docs/console.md).

:class:`Console` is a viewer for :func:`netpen.live.run_live` (``viewers=[Console()]``, or
``netpen live --console``): a local web app (Starlette on uvicorn, in its own thread) whose
page shows what the autonomy believes and sends the operator's commands, buttons, keyboard
and gamepad, through the run's :class:`~netpen.live.operator_link.OperatorLink`.
Who may command: :mod:`netpen.console.security`.
"""

from netpen.console.server import Console, create_app

__all__ = ["Console", "create_app"]
