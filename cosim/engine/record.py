"""The rows of a run, streamed to CSV in fmpy's layout (``fmpy.util.read_csv`` reads it back)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: Rows buffered before they are written.
CHUNK = 4096


class Recorder:
    """Rows of the result, streamed to CSV in fmpy's layout, optionally kept."""

    def __init__(self, columns, csv: Path | None, keep: bool):
        self.columns = columns
        self.buf = np.empty((CHUNK, len(columns)))
        self.n = 0
        self.kept = [] if keep else None
        self.file = None
        if csv is not None:
            csv.parent.mkdir(parents=True, exist_ok=True)
            self.file = open(csv, "w")
            self.file.write(",".join(f'"{c}"' for c in columns) + "\n")

    def row(self):
        if self.n == CHUNK:
            self.flush()
        r = self.buf[self.n]
        self.n += 1
        return r

    def flush(self):
        if self.n:
            chunk = self.buf[: self.n]
            if self.file:
                np.savetxt(self.file, chunk, fmt="%.16g", delimiter=",")
            if self.kept is not None:
                self.kept.append(chunk.copy())
            self.n = 0

    def close(self):
        self.flush()
        if self.file:
            self.file.close()
        if self.kept is None:
            return None
        data = np.concatenate(self.kept) if self.kept else np.empty((0, len(self.columns)))
        return np.rec.fromarrays(data.T, names=self.columns) if len(self.columns) else None
