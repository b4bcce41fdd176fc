"""The optional parts of netpen, and the one message that says how to get a missing one.

The default install (``pip install -e .``) runs every simulation command: ``netpen run``,
``inspect``, ``check``, ``sweep`` and ``envelope`` (process engine) and ``reproduce``. Each
other feature imports its library only when it is used, through :func:`require` (or
:func:`deferred_import` for a module-level name), so that using it without its extra raises
:class:`MissingExtraError` (an :class:`ImportError`) whose message is one line naming the
feature and the extra; the command line prints that line and exits 2.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = [
    "EXTRAS",
    "INSTALL_COMMAND",
    "MissingExtraError",
    "deferred_import",
    "is_installed",
    "missing_extra_message",
    "require",
]

# extra (pyproject.toml [project.optional-dependencies]) -> the top-level modules netpen imports from it
EXTRAS: dict[str, tuple[str, ...]] = {
    "vision": ("cv2",),
    "export": ("mcap",),
    "mesh": ("trimesh",),
    "tune": ("optuna",),
    "dask": ("dask", "distributed"),
    "ray": ("ray",),
    "live": ("pymavlink", "crcmod", "serial"),
    "console": ("starlette", "uvicorn", "websockets"),
    "foxglove": ("foxglove",),
}
# from a checkout, with the versions the project is tested with
INSTALL_COMMAND = "pip install -c constraints.txt -e '.[{extra}]'"


def missing_extra_message(feature: str, extra: str, module: str | None = None) -> str:
    """The one line for a feature used without its extra.

    Parameters
    ----------
    feature : str
        What was used, as the user named it (``"netpen export"``, ``"net.kind = 'mesh'"``).
    extra : str
        The extra that installs what it needs (a key of :data:`EXTRAS`).
    module : str, optional
        The module that is missing, named in the message.

    Returns
    -------
    str
        ``"<feature>: needs the '<extra>' extra (<module> is not installed): pip install ..."``.
    """
    missing = f" ({module} is not installed)" if module else ""
    return f"{feature}: needs the '{extra}' extra{missing}: {INSTALL_COMMAND.format(extra=extra)}"


class MissingExtraError(ImportError):
    """A feature was used whose optional library is not installed; the message is one line.

    Parameters
    ----------
    feature : str
        What was used (:func:`missing_extra_message`).
    extra : str
        The extra that installs it.
    module : str
        The module that could not be imported.

    Attributes
    ----------
    feature, extra : str
        As given; ``name`` (of :class:`ImportError`) is the missing module.
    """

    def __init__(self, feature: str, extra: str, module: str):
        super().__init__(missing_extra_message(feature, extra, module), name=module)
        self.feature = feature
        self.extra = extra


def _is_missing(exc: ImportError, module: str) -> bool:
    """Whether ``exc`` says ``module`` (or a module it imports from its own package) is absent,
    rather than that something inside an installed library failed to import."""
    top = module.split(".")[0]
    return exc.name is None or exc.name.split(".")[0] == top or isinstance(exc, MissingExtraError)


def require(module: str, feature: str, extra: str) -> ModuleType:
    """Import an optional module, or raise the one-line error naming the feature and the extra.

    Parameters
    ----------
    module : str
        The module to import (``"cv2"``, ``"mcap.writer"``).
    feature : str
        What needs it, as the user named it.
    extra : str
        The extra that installs it.

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    MissingExtraError
        The module (its distribution) is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if not _is_missing(exc, module):
            raise  # installed but broken: its own error says more than ours
        raise MissingExtraError(feature, extra, module.split(".")[0]) from exc


def is_installed(module: str) -> bool:
    """Whether an optional module imports (imports it).

    Parameters
    ----------
    module : str
        The module's name.

    Returns
    -------
    bool
        True when ``import module`` succeeds.
    """
    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


class _DeferredModule:
    """Stands for a module until an attribute is read; then imports it (:func:`require`)."""

    def __init__(self, module: str, feature: str, extra: str):
        self._spec = (module, feature, extra)
        self._module: ModuleType | None = None

    def __getattr__(self, attr: str):
        # only reached for names not set on the proxy: the module's attributes
        if self._module is None:
            self._module = require(*self._spec)
        return getattr(self._module, attr)

    def __repr__(self) -> str:
        return f"<deferred import of {self._spec[0]!r} (the {self._spec[2]!r} extra)>"


def deferred_import(module: str, feature: str, extra: str):
    """A module-level name for an optional module, imported when first used.

    ``cv2 = deferred_import("cv2", "hole detection", "vision")`` lets the rest of a module (its
    dataclasses, its pure-NumPy helpers) be imported without the extra; the first ``cv2.<name>``
    imports OpenCV or raises :class:`MissingExtraError`.

    Parameters
    ----------
    module : str
        The module's name.
    feature : str
        What needs it, as the user named it.
    extra : str
        The extra that installs it.

    Returns
    -------
    object
        A proxy whose attributes are the module's.
    """
    return _DeferredModule(module, feature, extra)
