"""The rows of a run, streamed to CSV in fmpy's layout (``fmpy.util.read_csv`` reads it back)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: Rows buffered before they are written.
CHUNK = 4096


def write_header(file, columns) -> None:
    """The CSV's first line: the quoted column names."""
    file.write(",".join(f'"{c}"' for c in columns) + "\n")


def write_rows(file, rows) -> None:
    """Rows (a 2-D float array) as CSV lines, every double to its 16 significant digits."""
    np.savetxt(file, rows, fmt="%.16g", delimiter=",")


def write_csv(path, data) -> Path:
    """A run's rows (``Result.data``, a structured array) to ``path`` as the master streams them."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = data.dtype.names
    with open(path, "w") as fh:
        write_header(fh, names)
        write_rows(fh, np.column_stack([np.asarray(data[c], dtype=float) for c in names]))
    return path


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
            write_header(self.file, columns)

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
                write_rows(self.file, chunk)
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
