"""The streamed Parquet writer (io.tables.write_parquet_stream): written by a thread of its
own, hashed as it is written, errors and interrupts as without the thread (issue 11); and
the digests a staged folder is given (io.files.StagedOutput.record_sha256)."""

from __future__ import annotations

import hashlib
import os
import threading
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from railspectrum.io import RUN_FOLDER, StagedOutput, write_parquet_stream
from railspectrum.io import tables as tables_module
from railspectrum.io.files import FileDigest, file_sha256

SCHEMA = pa.schema([("slew_deg", pa.float64()), ("x_mm", pa.float64()),
                    ("kind", pa.dictionary(pa.int8(), pa.string())), ("ok", pa.bool_())])


def _tables(count: int = 5, rows: int = 20_000) -> list[pa.Table]:
    rng = np.random.default_rng(3)
    kinds = pa.array(["a", "b", "c"])
    out = []
    for k in range(count):
        out.append(pa.Table.from_arrays([
            pa.array(np.full(rows, float(k))), pa.array(rng.normal(size=rows)),
            pa.DictionaryArray.from_arrays(pa.array(rng.integers(0, 3, rows), pa.int8()),
                                           kinds),
            pa.array(rng.random(rows) < 0.5)], schema=SCHEMA))
    return out


def _ours() -> set[threading.Thread]:
    return {t for t in threading.enumerate() if t.name.startswith("railspectrum-")}


@pytest.mark.parametrize("background", [True, False])
def test_the_digest_is_that_of_the_file_read_back(tmp_path: Path, background: bool) -> None:
    path = tmp_path / "t.parquet"
    stream = write_parquet_stream(path, SCHEMA, ["x_mm"], background=background)
    with stream as write:
        for table in _tables():
            write(table)
    assert stream.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert pq.read_table(path).equals(pa.concat_tables(_tables()))
    assert pq.ParquetFile(path).metadata.num_row_groups == 5
    assert not _ours()


def test_the_thread_changes_no_byte(tmp_path: Path) -> None:
    for background in (True, False):
        with write_parquet_stream(tmp_path / f"{background}.parquet", SCHEMA,
                                  background=background) as write:
            for table in _tables():
                write(table)
    assert (tmp_path / "True.parquet").read_bytes() == (tmp_path / "False.parquet").read_bytes()


def test_an_error_of_the_writer_reaches_the_caller_unchanged(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The writer's own exception (the same object), from a later write or the end of the
    block; no thread is left, the file is closed."""
    real = pq.ParquetWriter.write_table
    calls: list[int] = []
    error = OSError(28, "No space left on device")

    def failing(self: pq.ParquetWriter, table: pa.Table, row_group_size: int | None = None
                ) -> None:
        calls.append(1)
        if len(calls) == 2:
            raise error
        real(self, table)

    monkeypatch.setattr(pq.ParquetWriter, "write_table", failing)
    stream = write_parquet_stream(tmp_path / "t.parquet", SCHEMA)
    with pytest.raises(OSError) as caught, stream as write:
        for table in _tables():
            write(table)
    assert caught.value is error
    assert stream.sha256 is None and not _ours()
    assert len(calls) == 2  # nothing more was written after the error


def test_an_error_in_the_last_row_group_is_raised_as_the_block_ends(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def failing(self: pq.ParquetWriter, table: pa.Table, row_group_size: int | None = None
                ) -> None:
        raise ValueError("bad table")

    monkeypatch.setattr(pq.ParquetWriter, "write_table", failing)
    with pytest.raises(ValueError, match=r"^bad table$"), \
            write_parquet_stream(tmp_path / "t.parquet", SCHEMA) as write:
        write(_tables(1)[0])
    assert not _ours()


def test_an_interrupt_in_the_block_ends_the_threads(tmp_path: Path) -> None:
    class Interrupt(BaseException):
        pass

    stream = write_parquet_stream(tmp_path / "t.parquet", SCHEMA)
    with pytest.raises(Interrupt), stream as write:
        for table in _tables(3):
            write(table)
        raise Interrupt
    assert stream.sha256 is None and not _ours()


def test_the_thread_holds_at_most_the_tables_written_ahead(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``write`` waits while WRITE_AHEAD_TABLES tables are still being written: memory stays
    bounded however slow the disk."""
    gate = threading.Event()
    real = pq.ParquetWriter.write_table
    started: list[int] = []

    def slow(self: pq.ParquetWriter, table: pa.Table, row_group_size: int | None = None
             ) -> None:
        started.append(1)
        gate.wait(10)
        real(self, table)

    monkeypatch.setattr(pq.ParquetWriter, "write_table", slow)
    handed: list[int] = []
    with write_parquet_stream(tmp_path / "t.parquet", SCHEMA) as write:
        tables = _tables(4)

        def feed() -> None:
            for table in tables:
                write(table)
                handed.append(1)

        feeder = threading.Thread(target=feed)
        feeder.start()
        feeder.join(0.3)
        assert len(handed) == tables_module.WRITE_AHEAD_TABLES == 1  # the second waits
        gate.set()
        feeder.join(10)
    assert len(handed) == 4 and pq.read_table(tmp_path / "t.parquet").num_rows == 80_000


def test_file_digest_hashes_what_was_written_piece_by_piece(tmp_path: Path) -> None:
    path = tmp_path / "f.bin"
    data = np.random.default_rng(1).bytes(9 << 20)
    with open(path, "wb") as f:
        digest = FileDigest(path)
        for cut in (0, 1, 5 << 20, 5 << 20, len(data)):
            f.write(data[digest.size:cut])
            f.flush()
            digest.update_to(cut)
    digest.close()
    assert digest.hexdigest() == hashlib.sha256(data).hexdigest()


def test_file_digest_makes_each_piece_durable_as_it_goes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each update waits for the file's bytes so far to be on disk (fdatasync) after
    hashing them, so the commit's fsync has only the last piece left (issue 11); a disk
    error there is raised, not passed over."""
    from railspectrum.io import files

    synced: list[tuple[int, int]] = []

    def fdatasync(fd: int) -> None:
        synced.append((digest.size, os.fstat(fd).st_size))

    monkeypatch.setattr(files, "_fdatasync", fdatasync)
    path = tmp_path / "f.bin"
    with open(path, "wb") as f:
        digest = FileDigest(path)
        for cut in (3, 10, 10 << 20):
            f.write(b"x" * (cut - digest.size))
            f.flush()
            digest.update_to(cut)
        assert synced == [(3, 3), (10, 10), (10 << 20, 10 << 20)]

        def failing(fd: int) -> None:
            raise OSError(5, "Input/output error")

        monkeypatch.setattr(files, "_fdatasync", failing)
        f.write(b"y")
        f.flush()
        with pytest.raises(OSError, match="Input/output error"):
            digest.update_to((10 << 20) + 1)
    digest.close()


def test_a_recorded_digest_stands_only_for_the_file_as_it_was(tmp_path: Path) -> None:
    with StagedOutput(tmp_path / "out", kind=RUN_FOLDER) as stage:
        stage.path("positions.parquet").write_bytes(b"abc")
        stage.path("spectrum.csv").write_bytes(b"x\n")
        stage.record_sha256("positions.parquet", "recorded")
        assert stage.manifest() == {"positions.parquet": "recorded",
                                    "spectrum.csv": file_sha256(stage.path("spectrum.csv"))}
        stage.path("positions.parquet").write_bytes(b"abcd")  # changed since: read again
        assert stage.manifest()["positions.parquet"] == hashlib.sha256(b"abcd").hexdigest()


def test_the_threads_start_with_the_signals_held(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """A pool starts its thread inside submit, and Thread.start waits for it: a signal's
    interrupt raised there would leave a thread the pool does not know (not joined on
    shutdown, writing on while the file closes). The submits of the writer and of the
    hashing run with SIGINT, SIGTERM and SIGHUP held."""
    import signal
    from concurrent.futures import ThreadPoolExecutor

    held: list[bool] = []
    real = ThreadPoolExecutor.submit

    def submit(self: ThreadPoolExecutor, fn: object, /, *args: object) -> object:
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, [])
        held.append({signal.SIGINT, signal.SIGTERM, signal.SIGHUP} <= mask)
        return real(self, fn, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(ThreadPoolExecutor, "submit", submit)
    with write_parquet_stream(tmp_path / "t.parquet", SCHEMA) as write:
        for table in _tables(3):
            write(table)
    assert len(held) >= 4 and all(held)
    assert signal.SIGTERM not in signal.pthread_sigmask(signal.SIG_BLOCK, [])


def test_after_an_error_the_file_closes_only_when_the_writer_is_done(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The block fails while a row group is being written: the stream waits for it before
    the writer and the file are closed (and removes nothing: the stage does)."""
    import time

    real = tables_module.write_parquet_stream._write_table
    finished: list[float] = []

    def slow(self: object, table: pa.Table) -> None:
        time.sleep(0.3)
        real(self, table)  # type: ignore[arg-type]
        finished.append(time.monotonic())

    monkeypatch.setattr(tables_module.write_parquet_stream, "_write_table", slow)
    with pytest.raises(RuntimeError, match=r"^the block failed$"), \
            write_parquet_stream(tmp_path / "t.parquet", SCHEMA) as write:
        write(_tables(1)[0])
        raise RuntimeError("the block failed")
    assert finished and finished[0] <= time.monotonic()
    assert not _ours()
