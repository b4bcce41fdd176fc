"""Columnar run log, written while the run goes.

During a run rows go to ``log.arrows`` (Arrow IPC stream), flushed in small
batches: every complete batch is on disk, so a crash or a kill -9 loses at
most the last fraction of a second. When the run ends (normally or by an
exception) the stream is converted to ``log.parquet`` and removed.
:func:`read_log` reads either, so a killed run's partial log can still be
opened.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.ipc as ipc
import pyarrow.parquet as pq

STREAM_NAME = "log.arrows"
PARQUET_NAME = "log.parquet"

# -- the log's columns, declared once (both engines write them in this order) -----------------
# the truth and the delivered forces, one float each per control tick
STATE_COLUMNS = (
    "t_s", "north_m", "east_m", "down_m", "roll_rad", "pitch_rad", "yaw_rad",
    "u_mps", "v_mps", "w_mps", "p_radps", "q_radps", "r_radps",
    "d_true_m", "ye_true_m", "psi_true_rad", "tau_x_n", "tau_y_n", "tau_z_n", "tau_n_nm",
)  # fmt: skip
RANGE_COLUMNS = tuple(f"range_{j}_m" for j in range(1, 5))  # the DVL's slant ranges (NaN: invalid)
WATER_COLUMNS = ("water_n_mps", "water_e_mps", "water_d_mps")  # current + wave orbital velocity, {n}


def thrust_columns(n_thrusters: int) -> tuple[str, ...]:
    """``thrust_1_n`` ... per thruster, in the vehicle file's order.

    Parameters
    ----------
    n_thrusters : int
        Number of thrusters.

    Returns
    -------
    tuple of str
        The thrust column names (N).
    """
    return tuple(f"thrust_{i}_n" for i in range(1, n_thrusters + 1))


def log_columns(n_thrusters: int) -> tuple[str, ...]:
    """Every column of a run's log, in order: truth, thrusts, ranges, water, the brain's telemetry.

    Parameters
    ----------
    n_thrusters : int
        Number of thrusters of the simulated vehicle.

    Returns
    -------
    tuple of str
        The column names (units in their suffixes, docs/outputs.md).
    """
    from netpen.brain.telemetry import TELEMETRY_KEYS, TELEMETRY_STRING_KEYS

    return (
        STATE_COLUMNS + thrust_columns(n_thrusters) + RANGE_COLUMNS + WATER_COLUMNS
        + TELEMETRY_KEYS + TELEMETRY_STRING_KEYS
    )  # fmt: skip


FLUSH_INTERVAL_S = 0.5  # the longest real time a streamed log holds rows back (what a kill can lose)


class RunLog:
    """Collects one row per control tick; streams to disk when given a folder.

    Rows are buffered and written as Arrow record batches of ``batch_rows`` rows, or sooner when
    ``flush_interval_s`` has passed since the last write. A stale log.arrows/log.parquet in the
    folder is removed on creation.

    Parameters
    ----------
    out_dir : pathlib.Path or None
        Run folder for log.arrows (while running) and log.parquet (after :meth:`close`); None
        keeps the log in memory only.
    batch_rows : int
        Rows per batch written.
    flush_interval_s : float
        Longest wall-clock time between writes while rows arrive, s.
    """

    def __init__(
        self, out_dir: Path | None, batch_rows: int = 50, flush_interval_s: float = FLUSH_INTERVAL_S
    ):
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.batch_rows = batch_rows
        self.flush_interval_s = flush_interval_s
        self._columns: list[str] | None = None
        # buffered rows, each one tuple appended in one step: a signal between two bytecodes
        # leaves a row in whole or not at all, never a column longer than the others
        self._rows: list[tuple] = []
        self._written_rows = 0
        self._batches: list[pa.RecordBatch] = []
        self._schema: pa.Schema | None = None
        self._sink = None
        self._writer = None
        self._last_flush = time.monotonic()
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            for stale in (STREAM_NAME, PARQUET_NAME):
                (self.out_dir / stale).unlink(missing_ok=True)

    def append(self, row: dict) -> None:
        """Append one row; the first row fixes the columns and their types (str or float64).

        Parameters
        ----------
        row : dict
            Column name to value; every later row must have the first row's keys.
        """
        if self._columns is None:
            self._columns = list(row)
            self._schema = pa.schema(
                [pa.field(k, pa.string() if isinstance(v, str) else pa.float64()) for k, v in row.items()]
            )
        self._rows.append(tuple(row[k] for k in self._columns))
        if len(self._rows) >= self.batch_rows or time.monotonic() - self._last_flush > self.flush_interval_s:
            self.flush()

    @property
    def rows(self) -> int:
        """int: The rows appended so far (written and buffered)."""
        return self._written_rows + len(self._rows)

    def append_columns(self, columns: dict) -> None:
        """Append many rows at once, as columns; written at once (after any buffered rows).

        Parameters
        ----------
        columns : dict
            Column name to a float array or a list of str, all of one length; fixes the columns
            when it comes first.
        """
        if self._columns is None:
            self._columns = list(columns)
            self._schema = pa.schema(
                [
                    pa.field(k, pa.string() if isinstance(v, list) else pa.float64())
                    for k, v in columns.items()
                ]
            )
        self.flush()  # rows appended one by one go first
        batch = pa.RecordBatch.from_pydict({k: columns[k] for k in self._columns}, schema=self._schema)
        self._write(batch)

    def _write(self, batch: pa.RecordBatch) -> None:
        self._batches.append(batch)
        self._written_rows += batch.num_rows
        self._last_flush = time.monotonic()
        if self.out_dir is not None:
            if self._writer is None:
                self._sink = open(self.out_dir / STREAM_NAME, "wb")  # noqa: SIM115 - kept open
                self._writer = ipc.new_stream(self._sink, self._schema)
            self._writer.write_batch(batch)
            self._sink.flush()

    def flush(self) -> None:
        """Write the buffered rows as one batch (nothing when the buffer is empty)."""
        if not self._rows:
            return
        rows, self._rows = self._rows, []
        batch = pa.RecordBatch.from_pydict(
            {k: [r[i] for r in rows] for i, k in enumerate(self._columns)}, schema=self._schema
        )
        self._write(batch)

    def close(self) -> pa.Table:
        """Flush, write log.parquet (if streaming, removing log.arrows) and return the whole table.

        Returns
        -------
        pyarrow.Table
            Every row appended (an empty table when none was).
        """
        self.flush()
        table = (
            pa.Table.from_batches(self._batches, schema=self._schema)
            if self._schema is not None
            else pa.table({})
        )
        if self.out_dir is not None:
            if self._writer is not None:
                self._writer.close()
                self._sink.close()
            pq.write_table(table, self.out_dir / PARQUET_NAME)
            (self.out_dir / STREAM_NAME).unlink(missing_ok=True)
        return table


def read_log(out_dir: str | Path) -> pa.Table:
    """The log of a run folder: log.parquet, or what a killed run streamed before it died.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        A run folder (``netpen run --out DIR``).

    Returns
    -------
    pyarrow.Table
        One row per control tick, the columns of docs/outputs.md
        (``table.column("ye_true_m").to_numpy()``, or ``table.to_pandas()`` with pandas).

    Raises
    ------
    FileNotFoundError
        When the folder holds neither file, or the stream no complete batch.
    """
    out = Path(out_dir)
    if (out / PARQUET_NAME).is_file():
        return pq.read_table(out / PARQUET_NAME)
    stream = out / STREAM_NAME
    if not stream.is_file():
        raise FileNotFoundError(f"no {PARQUET_NAME} or {STREAM_NAME} in {out}")
    batches = []
    with open(stream, "rb") as fh:
        try:
            reader = ipc.open_stream(fh)
            for batch in reader:  # a truncated final batch ends the loop with an error
                batches.append(batch)
        except (pa.ArrowInvalid, OSError):
            pass
    if not batches:
        raise FileNotFoundError(f"{stream} holds no complete batch")
    return pa.Table.from_batches(batches)


def columns_of(table: pa.Table) -> dict[str, np.ndarray]:
    """A log table as a dict of NumPy columns.

    Parameters
    ----------
    table : pyarrow.Table
        A run log (:func:`read_log`).

    Returns
    -------
    dict of str to numpy.ndarray
        Column name to its values, units as in the column name (docs/outputs.md).
    """
    return {name: table.column(name).to_numpy() for name in table.column_names}
