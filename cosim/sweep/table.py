"""The sweep's table: one row per case, written to Parquet while the cases finish.

The rows go to ``DIR/table/part-NNNNN.parquet`` in batches (every
``FLUSH_ROWS`` rows or ``FLUSH_SECONDS``, whichever comes first), each part
written to a temporary name and renamed, so a sweep stopped at any point
leaves whole parts holding every case finished before the last flush.
``pandas.read_parquet(DIR / "table")`` reads the folder as one table (and
``xarray.Dataset.from_dataframe`` takes it from there). At the end the sweep
also writes the rows of the spec's cases, sorted by case, to ``DIR/cases.parquet``
(``cosim.sweep.runner``).

Resuming: ``CaseTable.done(fmu_set)`` gives the keys of the cases that already
have a row computed with the same FMU set; the runner skips those.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

#: Rows buffered before a part is written.
FLUSH_ROWS = 64
#: Longest time a finished case waits in the buffer [s].
FLUSH_SECONDS = 5.0


class CaseTable:
    """Parquet parts of a sweep's rows under ``folder``, with a fixed schema.

    Parameters
    ----------
    folder : path
        The sweep's output folder; the parts go to ``folder/table``.
    schema : pyarrow.Schema
        Columns of every row.
    """

    def __init__(self, folder, schema: pa.Schema):
        self.folder = Path(folder)
        self.parts = self.folder / "table"
        self.parts.mkdir(parents=True, exist_ok=True)
        self.schema = schema
        self.buffer: list = []
        self.last_flush = time.monotonic()
        existing = sorted(self.parts.glob("part-*.parquet"))
        self.next_part = 1 + max((int(p.stem.split("-")[1]) for p in existing), default=-1)

    def read(self):
        """Every row written so far, as a pandas DataFrame (empty if none), one row per key (the last)."""
        import pandas as pd
        files = sorted(self.parts.glob("part-*.parquet"))
        if not files:
            return pd.DataFrame(columns=self.schema.names)
        frames = [pq.read_table(f).to_pandas() for f in files]
        df = pd.concat(frames, ignore_index=True)
        return df.drop_duplicates(subset=["key", "fmu_set"], keep="last")

    def done(self, fmu_set: str) -> set:
        """Keys of the cases that have a row computed with the FMU set ``fmu_set``."""
        df = self.read()
        if df.empty:
            return set()
        return set(df.loc[df["fmu_set"] == fmu_set, "key"])

    def add(self, row: dict) -> None:
        """Buffer a row; write a part when the buffer is full or old enough."""
        self.buffer.append(row)
        if len(self.buffer) >= FLUSH_ROWS or time.monotonic() - self.last_flush >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as a new part."""
        self.last_flush = time.monotonic()
        if not self.buffer:
            return
        cols = {name: [r.get(name) for r in self.buffer] for name in self.schema.names}
        table = pa.table({n: pa.array(_clean(cols[n], self.schema.field(n).type), type=self.schema.field(n).type)
                          for n in self.schema.names}, schema=self.schema)
        path = self.parts / f"part-{self.next_part:05d}.parquet"
        tmp = path.with_suffix(".tmp")
        pq.write_table(table, tmp)
        tmp.replace(path)
        self.next_part += 1
        self.buffer = []


def _clean(values, typ):
    if pa.types.is_floating(typ):
        return [math.nan if v is None else float(v) for v in values]
    if pa.types.is_integer(typ):
        return [None if v is None else int(v) for v in values]
    if pa.types.is_string(typ):
        return [None if v is None else str(v) for v in values]
    return values
