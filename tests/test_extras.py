"""The default install runs every simulation command; an optional part missing is one line, exit 2.

Each command runs in a fresh interpreter whose imports of every optional library fail (a meta
path finder raising ModuleNotFoundError, as on an install without the extras), so the test
holds wherever the test extra has installed them all.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from netpen._extras import EXTRAS, MissingExtraError, deferred_import, missing_extra_message, require

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
BLOCKED = sorted({m for modules in EXTRAS.values() for m in modules} | {"playwright"})

# what the interpreter runs before the command line: every optional library fails to import
PRELUDE = textwrap.dedent(
    f"""
    import importlib.abc, sys

    BLOCKED = {BLOCKED!r}

    class _NotInstalled(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None

    sys.meta_path.insert(0, _NotInstalled())
    """
)
CLI = PRELUDE + "from netpen.cli import app\nsys.argv[0] = 'netpen'\napp()\n"


def _bare(args, cwd, code=CLI, timeout=240):
    """Run ``netpen ARGS`` (or ``code``) without the optional libraries."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(
        [sys.executable, "-c", code, *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _one_line(r, extra):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stdout + r.stderr
    assert len(lines) == 1, r.stderr
    assert f"'{extra}' extra" in lines[0] and f".[{extra}]" in lines[0], lines[0]
    assert "Traceback" not in r.stderr + r.stdout


def test_inspect_and_run_go_without_any_extra(tmp_path):
    r = _bare(["inspect", "--duration-s", "30", "--out", tmp_path / "inspect"], tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert (tmp_path / "inspect" / "report.html").is_file()
    assert pq.read_table(tmp_path / "inspect" / "log.parquet").num_rows > 0
    r = _bare(["run", "--duration-s", "20", "--no-figures", "--out", tmp_path / "run"], tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "run" / "metrics.json").is_file()


@pytest.mark.parametrize(
    ("args", "extra"),
    [
        (["export", "RUN"], "export"),
        (["detect", "image.png"], "vision"),
        (["tune", "tune.toml"], "tune"),
        (["sil"], "live"),
        (["replay", "recording"], "live"),
        (["check", EXAMPLES / "mesh-cage.toml"], "mesh"),
        (["run", EXAMPLES / "mesh-cage.toml"], "mesh"),
        (["inspect", EXAMPLES / "inspection-holes.toml"], "vision"),
    ],
    ids=["export", "detect", "tune", "sil", "replay", "check-mesh", "run-mesh", "inspect-images"],
)
def test_a_feature_without_its_extra_is_one_line_and_exit_2(tmp_path, args, extra):
    _one_line(_bare(args, tmp_path, timeout=120), extra)


def test_check_warns_of_a_scenario_this_install_cannot_run(tmp_path):
    r = _bare(["check", EXAMPLES / "inspection-holes.toml"], tmp_path, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    warning = [line for line in r.stderr.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1 and "'vision' extra" in warning[0]


def test_the_library_says_which_extra_a_call_needs(tmp_path):
    code = PRELUDE + textwrap.dedent(
        """
        import numpy as np
        import netpen
        from netpen._extras import MissingExtraError
        from netpen.vision import DetectorParams, detect_holes  # the settings import without OpenCV

        DetectorParams(threshold=0.4)
        try:
            detect_holes(np.zeros((64, 64), np.uint8))
        except MissingExtraError as exc:
            assert isinstance(exc, ImportError) and exc.name == "cv2" and exc.extra == "vision"
            print("detect:", exc)
        from netpen.export import export_mcap
        try:
            export_mcap("nowhere")
        except ImportError as exc:
            print("export:", exc)
        """
    )
    r = _bare([], tmp_path, code=code, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "detect: hole detection (netpen.vision): needs the 'vision' extra" in r.stdout
    assert "export: export to MCAP (netpen.export): needs the 'export' extra" in r.stdout


def test_require_and_deferred_import():
    assert require("json", "json", "none").dumps([1]) == "[1]"
    with pytest.raises(MissingExtraError, match=r"^feature x: needs the 'vision' extra \(no_such_mod"):
        require("no_such_mod_netpen.sub", "feature x", "vision")
    lazy = deferred_import("no_such_mod_netpen", "feature y", "mesh")  # nothing imported yet
    with pytest.raises(ImportError, match="feature y: needs the 'mesh' extra"):
        lazy.anything  # noqa: B018 - the first attribute imports
    assert deferred_import("math", "m", "none").sqrt(4.0) == 2.0
    assert (
        missing_extra_message("f", "tune")
        == "f: needs the 'tune' extra: pip install -c constraints.txt -e '.[tune]'"
    )
    assert np.isfinite(deferred_import("numpy", "n", "none").pi)
