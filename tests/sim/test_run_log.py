"""The run log: one row per tick, whole or not at all, however the run ends."""

import pyarrow.parquet as pq
import pytest

from netpen.sim.log import RunLog, read_log


def test_rows_count_what_was_appended_written_or_buffered(tmp_path):
    log = RunLog(tmp_path, batch_rows=3)
    for k in range(7):
        log.append({"t_s": 0.1 * k, "phase": "follow"})
        assert log.rows == k + 1  # 2 batches of 3 written, then 1 buffered
    table = log.close()
    assert log.rows == table.num_rows == 7
    assert pq.read_table(tmp_path / "log.parquet").column("t_s").to_pylist()[-1] == pytest.approx(0.6)


def test_an_interrupt_inside_an_append_leaves_no_ragged_row(tmp_path):
    """A signal raises between two bytecodes; one that comes while a row is being read leaves
    that row out whole and every column as long as the others."""
    log = RunLog(tmp_path, batch_rows=100)
    log.append({"t_s": 0.0, "d_m": 3.0})

    class Interrupting(dict):
        def __getitem__(self, key):  # the interrupt arrives while the second value is read
            if key == "d_m":
                raise KeyboardInterrupt
            return super().__getitem__(key)

    with pytest.raises(KeyboardInterrupt):
        log.append(Interrupting(t_s=0.1, d_m=2.9))
    log.append({"t_s": 0.2, "d_m": 2.8})
    table = log.close()
    assert table.column("t_s").to_pylist() == [0.0, 0.2] and table.column("d_m").to_pylist() == [3.0, 2.8]
    assert log.rows == 2 and read_log(tmp_path).num_rows == 2
