"""The installed dependency set is the locked one (constraints.txt), so a fresh install today
and in a month computes the same numbers."""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "constraints.txt"
# installed by venv or pip themselves, or the project: not part of the dependency set
NOT_LOCKED = {"pip", "setuptools", "wheel", "netpen"}


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        assert sep, f"constraints.txt: {line!r} is not name==version"
        pins[_canonical(name)] = version.strip()
    return pins


def _installed() -> dict[str, str]:
    return {_canonical(d.metadata["Name"]): d.version for d in metadata.distributions()}


def test_every_installed_package_is_at_its_locked_version():
    pins, installed = _lock(), _installed()
    wrong = {n: (v, pins[n]) for n, v in installed.items() if n in pins and v != pins[n]}
    assert not wrong, "installed (version, locked version): " + ", ".join(
        f"{n} {v} != {p}" for n, (v, p) in sorted(wrong.items())
    )


def test_nothing_installed_is_outside_the_lock():
    pins, installed = _lock(), _installed()
    unlocked = sorted(n for n in installed if n not in pins and n not in NOT_LOCKED)
    assert not unlocked, f"installed but not in constraints.txt (run bash tools/update-lock): {unlocked}"


def test_every_declared_dependency_is_locked():
    """The default set and every extra but ray (heavy, never installed by the tests) are pinned."""
    pins = _lock()
    requires = metadata.distribution("netpen").requires or []
    missing = []
    for text in requires:
        req = Requirement(text)
        marker = str(req.marker or "")
        if 'extra == "ray"' in marker:
            continue
        name = _canonical(req.name)
        if name not in pins:
            missing.append(name)
        elif pins[name] not in req.specifier:
            missing.append(f"{name} {pins[name]} outside {req.specifier}")
    assert not missing, f"declared but not locked: {missing}"
