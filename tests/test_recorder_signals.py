"""The run folder's recorder (orchestrator.output.Recorder): the master fills blocks, a writer
thread writes them. Whatever the moment Ctrl-C arrives or a write fails, the rows on disk, the
rows in commands/ and the rows the summary covers are the same; the buffer/commit protocol, row()
and a flush from another thread write the same bytes. Deterministic: the writer is joined (close,
flush) before anything is counted, and blocks have fixed lengths (flush_every = inf)."""
from __future__ import annotations

import errno
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

from orchestrator import load_scenario
from orchestrator.errors import OutputError
from orchestrator.guard import RunGuard
from orchestrator.output import Recorder, read_signals
from orchestrator.output import recorder as recorder_module
from orchestrator.output.rows import CSVRows
from orchestrator.summary import SummaryBuilder
from orchestrator.units import COLUMN, SIGNALS

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper_four_robots.toml"


def scenario():
    return load_scenario(SCENARIO, check_fmus=False)


@pytest.fixture(autouse=True)
def one_block_a_write(monkeypatch):
    """The writer writes each block by itself (it takes those waiting together otherwise, as many
    as the threads' timing gives), so that which write fails is which block."""
    monkeypatch.setattr(recorder_module, "BATCH", 1)


def rows_of(n_rows: int, n_robots: int, seed: int = 0) -> np.ndarray:
    """Random rows, robots far apart (no overlap warnings)."""
    rows = np.random.default_rng(seed).normal(size=(n_rows, n_robots, len(SIGNALS)))
    rows[:, :, COLUMN["x"]] += 10 * np.arange(n_robots)
    return rows


def on_disk(folder: Path, names) -> tuple[int, list[int]]:
    """Rows of signals.csv and of each commands file."""
    commands = [len((folder / "commands" / f"{r}.csv").read_text().splitlines()) - 1 for r in names]
    return len(read_signals(folder)["time"]), commands


def test_ctrl_c_while_the_writer_writes_a_block_leaves_block_and_summary_together(tmp_path):
    """SIGINT arrives (in the main thread) while the writer is inside a block's write: the writer
    finishes the block and its summary; the master stops at its next Python instruction."""
    sc = scenario()
    builder = SummaryBuilder(sc)
    recorder = Recorder(tmp_path, sc.robot_names, sc.h, builder, flush_every=float("inf"), thread=True)
    append = recorder.signals.append
    caught = threading.Event()
    calls = []

    def append_then_signal(*args):
        append(*args)
        calls.append(1)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # the main thread's handler raises there
            assert caught.wait(60)  # and the writer goes on only once the master has stopped

    recorder.signals.append = append_then_signal
    rows = rows_of(10_000, len(sc.robots))
    given = 0
    with RunGuard(lambda: recorder.rows, lambda: "", lambda message, code: None) as guard:
        recorder.shield = guard.deferred
        with pytest.raises(KeyboardInterrupt):
            for row in rows:
                recorder.row(row)
                given += 1
        caught.set()
    recorder.close()
    assert guard.signum == signal.SIGINT
    signals, commands = on_disk(tmp_path, sc.robot_names)
    assert signals == recorder.rows_written == builder.rows == commands[0] and len(set(commands)) == 1
    assert 1 + recorder.capacity <= signals <= given  # the block being written is whole
    assert np.array_equal(read_signals(tmp_path)["time"], np.arange(signals) * sc.h)


def test_ctrl_c_inside_an_inline_write_takes_effect_after_it(tmp_path):
    """Without a writer thread (a master in Python, row()), the master writes each block itself,
    inside the guard's shield: Ctrl-C there takes effect after the block and its summary."""
    sc = scenario()
    builder = SummaryBuilder(sc)
    recorder = Recorder(tmp_path, sc.robot_names, sc.h, builder)
    append = recorder.signals.append
    calls = []

    def append_then_signal(*args):
        append(*args)
        calls.append(1)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # the handler runs at the next bytecode boundary

    recorder.signals.append = append_then_signal
    with RunGuard(lambda: recorder.rows, lambda: "", lambda message, code: None) as guard:
        recorder.shield = guard.deferred
        with pytest.raises(KeyboardInterrupt):
            for row in rows_of(1000, len(sc.robots)):
                recorder.row(row)
    recorder.close()
    assert recorder._thread is None and guard.signum == signal.SIGINT
    signals, commands = on_disk(tmp_path, sc.robot_names)
    assert signals == recorder.rows_written == builder.rows == 1 + recorder.capacity == commands[0]


def _failing_writes(monkeypatch, path: Path, fail_at: int):
    """os.write to ``path`` fails with ENOSPC from its ``fail_at``-th call on (its header is call 0)."""
    real, calls = os.write, {}

    def write(fd, data):
        try:
            name = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            name = ""
        if name == str(path):
            calls[fd] = calls.get(fd, -1) + 1
            if calls[fd] >= fail_at:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr("orchestrator.output.rows.os.write", write)


@pytest.mark.parametrize("protocol", ["row", "buffer"])  # without a writer thread, and with one
def test_a_failed_write_keeps_every_row_before_it_and_raises_in_the_master(tmp_path, monkeypatch, protocol):
    """The third block's write to signals.csv fails (a full disk): the two blocks before it stay in
    every file and in the summary, that block leaves every file, nothing more is written, and the
    master's next commit raises the error, which names the file and what to do (close does not
    raise it again)."""
    sc = scenario()
    builder = SummaryBuilder(sc)
    _failing_writes(monkeypatch, (tmp_path / "signals.csv").resolve(), 3)
    recorder = Recorder(tmp_path, sc.robot_names, sc.h, builder, flush_every=float("inf"))
    rows = rows_of(400, len(sc.robots))
    given = 0
    with pytest.raises(OutputError) as err:
        if protocol == "row":
            for row in rows:
                recorder.row(row)
                given += 1
        else:
            while True:
                block = recorder.buffer()
                block[...] = rows[given:given + len(block)]
                given += len(block)
                recorder.commit(len(block))
    recorder.close()  # raised once only
    message = str(err.value)
    assert "signals.csv" in message and "the disk is full" in message and "free some space" in message
    cap = recorder.capacity  # without a writer thread (row), the master writes blocks twice as long
    kept = 1 + cap  # row 0 alone, then blocks of capacity rows
    signals, commands = on_disk(tmp_path, sc.robot_names)
    assert signals == recorder.rows_written == builder.rows == kept and commands == [kept] * len(sc.robots)
    assert given >= kept + cap - 1
    got = read_signals(tmp_path)
    assert np.array_equal(got[f"{sc.robot_names[1]}.x"], rows[:kept, 1, COLUMN["x"]])
    again = SummaryBuilder(sc)
    again.update(np.arange(1) * sc.h, rows[:1])
    again.update(np.arange(1, kept) * sc.h, rows[1:kept])
    assert builder.result() == again.result()


def test_a_formatting_error_names_the_file_and_is_raised_by_close(tmp_path):
    sc = scenario()
    builder = SummaryBuilder(sc)
    recorder = Recorder(tmp_path, sc.robot_names, sc.h, builder, flush_every=float("inf"), thread=True)
    fmt = recorder.signals._format
    calls = []

    def broken(table):
        calls.append(1)
        if len(calls) == 2:
            raise ValueError("no room")
        return fmt(table)

    recorder.signals._format = broken
    block = recorder.buffer()
    block[...] = rows_of(1, len(sc.robots))  # row 0, alone
    recorder.commit(1)
    block = recorder.buffer()
    block[...] = rows_of(len(block), len(sc.robots), seed=1)
    recorder.commit(len(block) - 1)  # the master may commit fewer rows than the block holds
    with pytest.raises(OutputError) as err:
        recorder.close()
    message = str(err.value)
    assert "formatting the rows for signals.csv failed" in message and "ValueError: no room" in message
    assert "report it" in message and f"t = {sc.h:.6g}" in message
    assert on_disk(tmp_path, sc.robot_names) == (1, [1] * len(sc.robots)) and builder.rows == 1


def _reference(folder: Path, sc, rows: np.ndarray) -> None:
    """The files the rows make when appended at once by the row writers themselves."""
    folder.mkdir()
    (folder / "commands").mkdir()
    times = np.arange(len(rows)) * sc.h
    for i, r in enumerate(sc.robot_names):
        f = CSVRows(folder / "commands" / f"{r}.csv", ["v_ref", "omega_ref"], header="time,v_ref,omega_ref")
        f.append(times, rows[:, i, [COLUMN["v_ref"], COLUMN["omega_ref"]]])
        f.close()
    columns = [f"{r}.{s}" for r in sc.robot_names for s, _ in SIGNALS]
    f = CSVRows(folder / "signals.csv", columns)
    f.append(times, rows)
    f.close()


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*.csv"))}


def test_buffer_commit_row_and_a_flush_from_another_thread_write_the_same_bytes(tmp_path):
    """Blocks of every length (commits of fewer rows than the block, of none), row() with its
    wall-time commits, and rows handed over by another thread mid-block (the watchdog's flush
    during a long step, through ``filled`` for a master in C): the same files, byte for byte, as
    the rows appended at once, and the same summary."""
    sc = scenario()
    rows = rows_of(700, len(sc.robots), seed=2)
    _reference(tmp_path / "ref", sc, rows)
    reference = _files(tmp_path / "ref")
    summaries = []

    def run(name: str, fill, thread=None) -> None:
        (tmp_path / name).mkdir()
        builder = SummaryBuilder(sc)
        recorder = Recorder(tmp_path / name, sc.robot_names, sc.h, builder, thread=thread)
        fill(recorder)
        recorder.close()
        assert _files(tmp_path / name) == reference, name
        assert recorder.rows_written == builder.rows == len(rows)
        summaries.append(builder.result())

    run("row", lambda rec: [rec.row(r) for r in rows])
    run("row-thread", lambda rec: [rec.row(r) for r in rows], thread=True)

    def blocks(rec, flushes: bool, rng=np.random.default_rng(3)):
        k = 0
        while k < len(rows):
            block = rec.buffer()
            assert block.flags.c_contiguous and block.dtype == np.float64
            m = min(int(rng.integers(0, len(block) + 1)), len(rows) - k)
            block[:m] = rows[k:k + m]
            if flushes and rng.random() < 0.3 and m:  # the watchdog's thread takes the rows counted so far
                rec.filled[0] = m - 1
                assert rec.flush(timeout=60, owner=False)
                assert rec.rows_written == k + m - 1
            rec.commit(m)
            k += m

    run("buffer", lambda rec: blocks(rec, False))
    run("buffer-flushed", lambda rec: blocks(rec, True))

    def rows_and_flushes(rec):
        for k, r in enumerate(rows):
            rec.row(r)
            if k % 97 == 5:
                assert rec.flush(timeout=60, owner=False) and rec.rows_written == k + 1

    run("flush", rows_and_flushes)
    run("flush-thread", rows_and_flushes, thread=True)
    # the summary takes row 0, then chunks of SUMMARY_ROWS rows, however the blocks came (a flush
    # from another thread hands it the rows so far: its sums may differ in the last bits)
    one = SummaryBuilder(sc)
    one.update(np.zeros(1), rows[:1])
    one.update(np.arange(1, len(rows)) * sc.h, rows[1:])
    assert summaries[0] == one.result() == summaries[1] == summaries[2]


def test_memory_is_two_blocks_whatever_the_run(tmp_path):
    """The master only ever gets the same two blocks (SIM_FLUSH s of rows), of at most BLOCK_BYTES
    bytes each."""
    sc = scenario()
    builder = SummaryBuilder(sc)
    recorder = Recorder(tmp_path, sc.robot_names, sc.h, builder, sim_flush=0.05)
    seen = set()
    row = rows_of(1, len(sc.robots))[0]
    for _ in range(60):
        block = recorder.buffer()
        seen.add(block.__array_interface__["data"][0])
        block[...] = row
        recorder.commit(len(block))
    recorder.close()
    assert len(seen) == recorder.blocks == 2
    assert recorder.capacity == 2  # half of 0.05 s at h = 0.01 s
    (tmp_path / "big").mkdir()
    big = Recorder(tmp_path / "big", [f"r{i}" for i in range(2000)], 0.001, SummaryBuilder(sc))
    assert big.capacity * 2000 * len(SIGNALS) * 8 <= recorder_module.BLOCK_BYTES < (big.capacity + 1) * 2000 * 112
    big.close()


def test_blocks_waiting_behind_a_slow_write_go_together_and_close_waits_for_them(tmp_path, monkeypatch):
    """The writer takes the blocks waiting for it together, up to the end marker: close() returns
    with every row on disk (the marker taken with them is not lost)."""
    monkeypatch.setattr(recorder_module, "BATCH", recorder_module.BLOCK)
    sc = scenario()
    builder = SummaryBuilder(sc)
    recorder = Recorder(tmp_path, sc.robot_names, sc.h, builder, flush_every=float("inf"), thread=True)
    go, real = threading.Event(), recorder._queue

    class Queue:  # lets the writer go on once the end marker is queued behind the blocks
        def put(self, item):
            real.put(item)
            if item is None:
                go.set()

        def get(self):
            return real.get()

        def get_nowait(self):
            return real.get_nowait()

    recorder._queue = Queue()
    append = recorder.signals.append

    def slow(*args):
        assert go.wait(60)
        append(*args)

    recorder.signals.append = slow
    rows = rows_of(1 + recorder.capacity, len(sc.robots))
    for block_rows in (rows[:1], rows[1:]):  # row 0 (the writer waits inside its write), then a block
        block = recorder.buffer()
        block[:len(block_rows)] = block_rows
        recorder.commit(len(block_rows))
    closing = threading.Thread(target=recorder.close)
    closing.start()
    closing.join(60)
    assert not closing.is_alive()
    assert on_disk(tmp_path, sc.robot_names) == (len(rows), [len(rows)] * len(sc.robots))
    assert builder.rows == recorder.rows_written == len(rows)
