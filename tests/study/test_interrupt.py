"""Ctrl-C on a running sweep: out within 2 s, saying how to resume."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def test_ctrl_c_stops_a_running_sweep_within_two_seconds(tmp_path):
    campaign = tmp_path / "long.toml"
    # runs long enough (several seconds each) to be in flight when the interrupt comes
    campaign.write_text('base = "default"\nseeds = [1, 2, 3, 4]\n[set]\nduration_s = 6000.0\n')
    out = tmp_path / "out"
    netpen = Path(sys.executable).with_name("netpen")
    proc = subprocess.Popen(
        [str(netpen), "sweep", str(campaign), "--out", str(out), "--workers", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, like a shell job: Ctrl-C reaches every process
    )
    try:
        deadline = time.monotonic() + 60.0
        while not (out / "base_scenario.toml").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(4.0)  # the workers are up and simulating
        assert proc.poll() is None, proc.communicate()
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30.0)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert took <= 2.0, f"took {took:.1f} s"
    assert proc.returncode == 130
    assert "run the same command again to resume" in " ".join(err.split())
    assert "Traceback" not in err
