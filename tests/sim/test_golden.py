"""Golden logs: every task and feature of the brain, every logged column, to 1e-9 (issue 10).

The logs in tests/golden were frozen from the reference engine before the GNC was
rewritten; a change of behaviour re-freezes them (``python -m tests.golden.freeze``) in
the commit that documents why.
"""

import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from netpen.sim.runner import simulate
from tests.golden.cases import cases

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
CASES = cases()


# telemetry added after the logs were frozen, each NaN while its feature is off (as in every case)
ADDED_SINCE_FROZEN = {
    "tau_ff_x_n": "issue 13: current feedforward",
    "tau_ff_y_n": "issue 13: current feedforward",
    "d_margin_m": "issue 13: adaptive safety margin",
    "wave_period_s": "issue 13: wave filter",
}


# ... and telemetry derived from a frozen column: psi_n_est_rad, the net normal, is psi_d less the
# heading offset guidance.look_ahead_yaw_deg (turned toward the travel direction)
DERIVED_SINCE_FROZEN = ("psi_n_est_rad",)


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_log_matches_the_golden_log(name):
    frozen = pq.read_table(GOLDEN / f"{name}.parquet")
    now = simulate(CASES[name]).log
    for column in ADDED_SINCE_FROZEN:  # a feature that is off logs nothing
        assert column not in frozen.column_names
        assert np.all(np.isnan(now.column(column).to_numpy(zero_copy_only=False))), f"{name}: {column}"
    g = CASES[name].guidance
    offset_rad = math.radians(g.look_ahead_yaw_deg) * (1.0 if g.direction == "starboard" else -1.0)
    psi_n, psi_d = now.column("psi_n_est_rad").to_numpy(), now.column("psi_d_rad").to_numpy()
    assert "psi_n_est_rad" not in frozen.column_names
    assert np.array_equal(np.isnan(psi_n), np.isnan(psi_d)), name
    finite = ~np.isnan(psi_n)
    gap = np.angle(np.exp(1j * (psi_d[finite] - offset_rad - psi_n[finite])))
    assert np.all(np.abs(gap) <= 1e-12), name
    now = now.drop_columns([*ADDED_SINCE_FROZEN, *DERIVED_SINCE_FROZEN])
    assert now.column_names == frozen.column_names
    assert now.num_rows == frozen.num_rows
    for column in frozen.column_names:
        a = frozen.column(column).to_numpy(zero_copy_only=False)
        b = now.column(column).to_numpy(zero_copy_only=False)
        if a.dtype.kind == "f":
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, equal_nan=True, err_msg=f"{name}: {column}")
        else:
            assert list(b) == list(a), f"{name}: {column}"
