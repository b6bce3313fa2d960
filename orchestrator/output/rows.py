"""Append-only row files for signals: CSV (the default) and Parquet.

Both take blocks of rows and put them on disk as they come, so a run's memory
does not grow with its length, and both keep the file readable whatever stops
the process: a block reaches the file whole or not at all.

- CSV: each block is formatted first, by one C call (``csrc/format.c``, in
  the :mod:`orchestrator.fastcall` library: Grisu2's round-trip digits), or
  with "%.17g" in Python where that library cannot be had; both texts parse to
  the same doubles. The block is then written with ``os.write`` until done.
  If a write fails part-way (a full disk, a file-size limit), the file is cut
  back to the last whole block, so it never ends in a torn line.
- Parquet: each block becomes one file of a Parquet dataset folder
  (``signals.parquet/part-00000.parquet``, ...), written under a temporary
  name and renamed into place. pandas, polars and pyarrow read the folder as
  one table.
"""
from __future__ import annotations

import ctypes
import errno
import os
import warnings
from pathlib import Path

import numpy as np

from ..errors import OutputError

#: Round-trip precision of the Python path, so equal runs give byte-equal files.
FLOAT_FORMAT = "%.17g"


def describe_os_error(exc: OSError, path: Path, rows: int) -> str:
    """What went wrong writing ``path``, in words a user can act on."""
    if exc.errno == errno.ENOSPC:
        what = "the disk is full"
        hint = "free some space, or record fewer rows (--output-interval) or to another --out"
    elif exc.errno == errno.EFBIG:
        what = "the file reached the size limit of this process or file system"
        hint = "raise the limit (ulimit -f), or record fewer rows (--output-interval, --format parquet)"
    else:
        what = os.strerror(exc.errno) if exc.errno else str(exc)
        hint = "check the output folder"
    return f"writing {path} failed after {rows} row(s): {what} ({errno.errorcode.get(exc.errno, exc.errno)}); {hint}"


class CSVRows:
    """``time`` and one column per name, one line per row, appended by block.

    Every number is written so that it parses back (``float``, numpy) to the
    same double: round-trip digits from the C formatter, or "%.17g" with
    ``fast=False`` or where the C library cannot be compiled
    (``LVCA_FASTCALL=0``, no compiler). Either way the same rows give the same
    bytes.
    """

    suffix = ".csv"

    def __init__(self, path: Path, columns: list[str], *, header: str | None = None, fast: bool = True):
        from .. import fastcall

        self.path = Path(path)
        self.rows = 0
        self._lib = fastcall.library() if fast else None
        self._ncols = len(columns) + 1
        self._line = ",".join([FLOAT_FORMAT] * self._ncols) + "\n"
        self._text = bytearray()  # the C formatter's output, reused from block to block
        self._room = 0  # rows it has room for
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._size = 0
        self._write(((",".join(["time", *columns]) if header is None else header) + "\n").encode())

    def append(self, times: np.ndarray, values: np.ndarray) -> None:
        """Append rows: ``times`` (m,) s and ``values`` (m, n_columns)."""
        m = len(times)
        if m == 0:
            return
        table = np.column_stack([times, values.reshape(m, -1)])
        if self._lib is None:
            self._write(((self._line * m) % tuple(table.ravel().tolist())).encode(), m)
        else:
            self._write(self._format(table), m)

    @staticmethod
    def append_each(files: list["CSVRows"], times: np.ndarray, values: np.ndarray) -> None:
        """Append the same ``times`` (m,) s to each of ``files`` (of the same columns), file i
        getting ``values[:, i]`` ((m, n_files, n_columns)); one C call formats them all."""
        m, n = len(times), len(files)
        if m == 0 or n == 0:
            return
        first = files[0]
        if first._lib is None or n == 1:
            for i, f in enumerate(files):
                f.append(times, values[:, i])
            return
        table = np.empty((n, m, first._ncols))
        table[:, :, 0] = times
        table[:, :, 1:] = values.transpose(1, 0, 2)
        text = first._format(table.reshape(n * m, first._ncols))
        ends = np.flatnonzero(np.frombuffer(text, dtype=np.uint8) == 10)[m - 1::m] + 1
        start = 0
        for f, end in zip(files, ends.tolist()):
            f._write(text[start:end], m)
            start = end

    def _format(self, table: np.ndarray) -> memoryview:
        """The block's CSV text, by one call to ``lvca_format_rows``."""
        table = np.ascontiguousarray(table, dtype=np.float64)
        m, ncols = table.shape
        assert ncols == self._ncols, (ncols, self._ncols)
        if m > self._room:  # the buffer grows to the largest block; a write is frequent, so no call more
            need = self._lib.lvca_format_capacity(table.size)
            self._text = bytearray(need)
            self._out = (ctypes.c_char * need).from_buffer(self._text)
            self._room = m
        need = len(self._text)
        n = self._lib.lvca_format_rows(table.__array_interface__["data"][0], m, ncols, self._out, need)
        if n > need:  # (size_t)-1: cannot happen with the bound above
            raise RuntimeError(f"lvca_format_rows: {need} bytes were not enough for {m} x {ncols} values")
        return memoryview(self._text)[:n]

    def _write(self, data: bytes, rows: int = 0) -> None:
        """Write ``data`` (``rows`` whole rows) or, if the write fails, none of it."""
        view = memoryview(data)
        done = 0
        try:
            while done < len(view):
                done += os.write(self._fd, view[done:])
        except OSError as exc:
            if done:
                self.rollback((self._size, self.rows))  # no torn line
            raise OutputError(exc.errno, describe_os_error(exc, self.path, self.rows)) from exc
        except BaseException:
            # a signal's exception (Ctrl-C, SIGTERM), raised as a write returned: the block is
            # cut off again, so that the file holds exactly the rows counted
            self.rollback((self._size, self.rows))
            raise
        self._size, self.rows = self._size + done, self.rows + rows

    def mark(self) -> tuple[int, int]:
        """Where the file ends now, for :meth:`rollback`: (bytes, rows)."""
        return self._size, self.rows

    def rollback(self, mark: tuple[int, int]) -> None:
        """Cut the file back to ``mark`` (shrinking a file works on a full disk and at a size limit)."""
        size, rows = mark
        os.ftruncate(self._fd, size)
        os.lseek(self._fd, size, os.SEEK_SET)
        self._size, self.rows = size, rows

    def sync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        fd, self._fd = self._fd, -1
        if fd >= 0:
            os.close(fd)


class ParquetRows:
    """A Parquet dataset folder, one part file per block (pyarrow, optional)."""

    suffix = ".parquet"

    def __init__(self, path: Path, columns: list[str]):
        try:
            import pyarrow  # noqa: F401
            import pyarrow.parquet  # noqa: F401
        except ImportError as exc:
            raise OutputError(0, "output_format = \"parquet\" needs pyarrow: pip install \"lvca-cosim[parquet]\" "
                              "(or pip install pyarrow), or use the default CSV") from exc
        self.path = Path(path)
        self.path.mkdir()
        self.columns = ["time", *columns]
        self.rows = 0
        self._parts = 0

    def append(self, times: np.ndarray, values: np.ndarray) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        m = len(times)
        if m == 0:
            return
        table = np.column_stack([times, values.reshape(m, -1)])
        arrow = pa.table({name: table[:, i] for i, name in enumerate(self.columns)})
        part = self.path / f"part-{self._parts:05d}.parquet"
        tmp = self.path / f".{part.name}.tmp"
        try:
            pq.write_table(arrow, tmp, compression="zstd")
            os.replace(tmp, part)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise OutputError(exc.errno, describe_os_error(exc, self.path, self.rows)) from exc
        self._parts += 1
        self.rows += m

    def mark(self) -> tuple[int, int]:
        """The parts and rows written so far, for :meth:`rollback`."""
        return self._parts, self.rows

    def rollback(self, mark: tuple[int, int]) -> None:
        """Remove the parts written after ``mark``."""
        parts, rows = mark
        for i in range(parts, self._parts):
            (self.path / f"part-{i:05d}.parquet").unlink(missing_ok=True)
        self._parts, self.rows = parts, rows

    def sync(self) -> None:
        fd = os.open(self.path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    def close(self) -> None:
        pass


FORMATS = {"csv": CSVRows, "parquet": ParquetRows}


def read_rows(path: Path) -> dict[str, np.ndarray]:
    """A row file (CSV, or a Parquet dataset folder) as column name -> array.

    A CSV whose last line is incomplete (a file copied while it was written)
    is read up to its last whole line.
    """
    path = Path(path)
    if path.is_dir():
        import pyarrow.parquet as pq

        parts = sorted(path.glob("part-*.parquet"))
        if not parts:
            raise FileNotFoundError(f"{path} holds no part-*.parquet file")
        table = pq.read_table(parts)
        return {name: table.column(name).to_numpy() for name in table.column_names}
    with open(path, "rb") as f:
        data = f.read()
    header, _, body = data.partition(b"\n")
    names = header.decode().strip().split(",")
    end = body.rfind(b"\n") + 1  # whole lines only
    text = body[:end].replace(b"\n", b",")
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # numpy's word for "stopped early"
        try:
            # one C pass and no Python object per value: a long run reads in bounded time and memory
            values = np.fromstring(text, dtype=float, sep=",") if end else np.empty(0)
        except (ValueError, DeprecationWarning) as exc:
            raise ValueError(f"{path}: not a table of numbers ({exc})") from None
    if values.size % len(names):
        raise ValueError(f"{path}: {values.size} values do not fill rows of {len(names)} columns")
    values = values.reshape(-1, len(names))
    return {name: values[:, i] for i, name in enumerate(names)}
