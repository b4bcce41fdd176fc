"""The compiled plant and the plain-Python reference (NETPEN_NO_JIT=1) are the same functions."""

import json
import os
import subprocess
import sys

import numpy as np

SCRIPT = """
import json, netpen
s = netpen.default_scenario().with_changes(duration_s=5.0, **{"waves.hs_m": 1.0, "current.speed_mps": 0.3})
r = netpen.simulate(s)
keys = ("north_m", "east_m", "down_m", "yaw_rad", "u_mps", "v_mps")
print(json.dumps({k: r.column(k).tolist() for k in keys}))
"""


def _run(no_jit: bool) -> dict:
    env = dict(os.environ, NETPEN_NO_JIT="1" if no_jit else "0")
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_compiled_and_reference_trajectories_agree():
    jit, ref = _run(False), _run(True)
    for key in jit:
        np.testing.assert_allclose(jit[key], ref[key], rtol=0, atol=1e-9, err_msg=key)
