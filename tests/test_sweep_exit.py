"""``netpen sweep`` exits 1 when a run of the campaign failed, and says how many."""

import subprocess
import sys
from pathlib import Path

NETPEN = Path(sys.executable).with_name("netpen")


def _sweep(tmp_path: Path, text: str, *args: str):
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(text)
    return subprocess.run(
        [str(NETPEN), "sweep", str(campaign), "--out", str(tmp_path / "out"), "--workers", "1", *args],
        capture_output=True,
        text=True,
        timeout=240,
    )


def test_a_failed_run_makes_the_sweep_exit_1(tmp_path):
    broken = tmp_path / "broken.obj"
    broken.write_text("this is not a mesh\n")  # fails when its run builds the net
    text = (
        'seeds = [1]\n[set]\nduration_s = 5.0\n[grid]\nnet = [{ kind = "wall" }, '
        f'{{ kind = "mesh", path = "{broken}" }}]\n'
    )
    r = _sweep(tmp_path, text)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 of 2 run(s) failed" in r.stderr and "Traceback" not in r.stderr
    # resumed: the failure is skipped, not forgotten
    r = _sweep(tmp_path, text)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 of 2 run(s) failed, 1 of them in an earlier invocation" in " ".join(r.stderr.split())


def test_a_sweep_of_good_runs_exits_0(tmp_path):
    r = _sweep(tmp_path, "seeds = [1, 2]\n[set]\nduration_s = 5.0\n")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "failed" not in r.stderr
