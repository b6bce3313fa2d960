"""The run folder: streamed rows, a truthful summary.json, and one reader for both formats."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .folder import RunFolder, read_summary, status_of
from .recorder import Recorder
from .rows import CSVRows, ParquetRows, read_rows

__all__ = ["RunFolder", "Recorder", "CSVRows", "ParquetRows", "read_rows", "read_signals", "read_summary",
           "status_of"]


def read_signals(path) -> dict[str, np.ndarray]:
    """The signals of a run as a dict of column name -> numpy array (``time`` in s, then
    ``<robot>.<signal>`` in the units of ``orchestrator.SIGNAL_UNITS``).

    ``path`` is a run folder (its ``signals.csv`` or ``signals.parquet``), or
    the signals file itself. Both formats give the same arrays, and a CSV cut off
    mid-line (a crashed run) is read up to its last whole row. Raises
    FileNotFoundError for a folder with no signals, ValueError for a file that is
    not a table of numbers.
    """
    path = Path(path)
    if path.is_dir() and path.suffix != ".parquet":
        for name in ("signals.csv", "signals.parquet"):
            if (path / name).exists():
                return read_rows(path / name)
        raise FileNotFoundError(f"{path} holds no signals.csv or signals.parquet; give a folder written by `lvca run`")
    return read_rows(path)
