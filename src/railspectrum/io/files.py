"""File primitives: a file written atomically, and an output folder replaced as a whole.

Nothing is ever half-written, and an output folder never mixes two runs:

* :func:`atomic_path` writes one file under a temporary name beside it and renames it into
  place when complete (``railspectrum draw --out FILE``, and every file inside a staged
  folder);
* :class:`StagedOutput` builds a whole new output folder beside the old one (a hidden
  sibling, ``.NAME.railspectrum-new-XXXXXXXX/tree``) and swaps it in with one exchange
  rename (Linux ``renameat2(RENAME_EXCHANGE)``), then removes the old tree. At any moment
  the folder holds either the complete previous output or the complete new one. Where the
  exchange is not available (another system, a file system without it) the old folder is
  renamed aside and the new one into place, and an interruption between the two is
  repaired by the next run into that folder.

A folder is replaced only if it is empty or was written by railspectrum (:class:`FolderKind`:
a run folder is recognised by the manifest in its ``summary.json``, a chart folder by its
``manifest.json``; folders of the previous version are recognised by their file names),
and only if it holds nothing else: a user's own file in it is never deleted, the folder is
refused instead (:class:`OutputRefused`). One process at a time writes a folder: a lock
file beside it (``.NAME.railspectrum-lock``, ``flock``, holding the pid) makes a second one
refuse (:class:`OutputBusy`). What a process killed outright (SIGKILL) leaves beside the
folder — its staging, recognised by its name and a marker file inside — is removed by the
next run into that folder.

Errors name the user's paths, never a temporary one; a full disk names the folder and the
space the output needs.

This module imports nothing of railspectrum's but :mod:`railspectrum.process` (the process's
signals, what it has written, its locks).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import functools
import hashlib
import json
import math
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from railspectrum.process import STATE, raise_if_lost, signals_held

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "CALIBRATION_FOLDER",
    "CHART_FOLDER",
    "REPLAY_FOLDER",
    "RUN_FOLDER",
    "STUDY_FOLDER",
    "TOOLS_FOLDER",
    "FileDigest",
    "FolderKind",
    "OutputBusy",
    "OutputError",
    "OutputRefused",
    "StagedOutput",
    "atomic_path",
    "file_sha256",
    "folder_lock",
    "format_bytes",
]

#: Marker file inside every staging folder (its first line is :data:`_MARKER_TEXT`).
MARKER_NAME = ".railspectrum-staging"
_MARKER_TEXT = "railspectrum staging folder: safe to delete when no railspectrum runs"
#: The new folder inside a staging folder (swapped with the output folder).
_TREE = "tree"
#: Where the old folder is renamed aside when the exchange rename is not available.
_OLD = "old"
#: Longest folder name used as it is in the names of the staging folder and lock file.
_MAX_TAG = 120
#: The temporary name :func:`atomic_path` gives a file: ``.NAME.XXXXXXXX.part``.
_PART = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]{8}\.part$")


class OutputError(Exception):
    """An output folder railspectrum will not write; ``path`` is the folder as given."""

    def __init__(self, path: str | Path, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path = str(path)
        self.reason = reason


class OutputRefused(OutputError):
    """The folder is not one railspectrum may replace (bad input: exit status 2)."""


class OutputBusy(OutputError):
    """Another railspectrum process is writing the folder (exit status 1)."""


# --------------------------------------------------------------------------------------
# Small helpers


def format_bytes(n: float) -> str:
    """A size in bytes in words: ``512 B``, ``3.1 MiB``, ``12 GiB``; beyond ``1024 EiB`` in
    powers of ten (``4.2e+24 B``). Any int or float, however large."""
    size = float(n) if n < 1e300 else math.inf
    if size < 1024:
        return f"{size:.0f} B"
    for unit in ("KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        size /= 1024.0
        if size < 1024:
            return f"{size:.1f} {unit}" if size < 100 else f"{size:.0f} {unit}"
    return f"{float(n):.2g} B" if n < 1e300 else f"10^{len(str(int(n))) - 1} B"


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


#: ``fdatasync`` where the system has it (the file's data and size, not its times), else
#: ``fsync``.
_fdatasync = getattr(os, "fdatasync", os.fsync)


class FileDigest:
    """The sha256 of a file that is being written, taken from its bytes piece by piece.

    The writer (pyarrow's, into the file by its own descriptor) goes on; :meth:`update_to`
    reads what has been written since the last call back (from the page cache: the bytes
    were just written) and hashes it, so that the digest of a large file is ready when the
    file is (:meth:`StagedOutput.record_sha256`), without reading it all again at the end.
    Each call then waits until the file's bytes written so far are on disk
    (``fdatasync``, in the hashing thread: the writer goes on meanwhile), so that the
    commit's ``fsync`` (:meth:`StagedOutput.commit`) has only the last piece left to wait
    for. Measured on the project's machine, the fine sweep's 550 MB file: that
    ``fsync`` took 0.5–0.8 s at the end of the run when the pieces were only handed to the
    disk as they were hashed (``sync_file_range``, which neither waits nor flushes the
    disk's cache); with each piece made durable as it goes, 0.001 s.

    Not for use by two threads at once. The file must only grow while it is hashed.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = open(path, "rb", buffering=0)  # closed by close()
        self._hash = hashlib.sha256()
        self._buffer = bytearray(_DIGEST_PIECE_BYTES)
        #: Bytes hashed so far.
        self.size = 0

    def update_to(self, size: int) -> None:
        """Hash the file's bytes from :attr:`size` to ``size``, then wait until they are on
        disk."""
        view = memoryview(self._buffer)
        self._file.seek(self.size)
        while self.size < size:
            n = self._file.readinto(view[:min(len(view), size - self.size)])
            if not n:
                raise OSError(errno.EIO, f"{self.path} is shorter than {size} bytes")
            self._hash.update(view[:n])
            self.size += n
        _fdatasync(self._file.fileno())

    def hexdigest(self) -> str:
        """The sha256 of the bytes hashed so far, hex."""
        return self._hash.hexdigest()

    def close(self) -> None:
        """Close the file (again: nothing)."""
        self._file.close()


#: The piece :class:`FileDigest` reads at a time, bytes.
_DIGEST_PIECE_BYTES = 4 << 20


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _user_name(rel: str) -> str:
    """A staged file's name as the user will see it (``.x.png.ab12cd34.part`` → ``x.png``)."""
    parts = rel.split("/")
    match = _PART.match(parts[-1])
    if match:
        parts[-1] = match["name"]
    return "/".join(parts)


# --------------------------------------------------------------------------------------
# Atomic files


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds.

    The file has the mode a new file gets (not ``mkstemp``'s 0600). An error that names the
    temporary file (``.x.png.ab12cd34.part: Read-only file system``) is raised naming
    ``path`` instead.
    """
    target = Path(path)
    tmp_path: Path | None = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part",
                                   dir=target.parent)
        os.close(fd)
        tmp_path = Path(tmp)
        tmp_path.chmod(0o666 & ~_umask())
        yield tmp_path
        os.replace(tmp_path, target)
    except OSError as exc:
        raise _renamed(exc, lambda p: str(target) if _is_temp_of(p, target) else p) from None
    finally:
        if tmp_path is not None:
            with contextlib.suppress(OSError):
                tmp_path.unlink()


def _is_temp_of(name: str, target: Path) -> bool:
    p = Path(name)
    return p.parent == target.parent and p.name.startswith(f".{target.name}.") and \
        p.name.endswith(".part")


def _renamed(exc: OSError, rename: Any) -> OSError:
    """``exc`` with its file names passed through ``rename`` (the same object if unchanged)."""
    names = [os.fsdecode(n) if isinstance(n, str | bytes | os.PathLike) else None
             for n in (exc.filename, exc.filename2)]
    new = [rename(n) if n is not None else None for n in names]
    if new == names or exc.errno is None:
        return exc
    return OSError(exc.errno, exc.strerror or str(exc), new[0], None, new[1])


# --------------------------------------------------------------------------------------
# What a folder of railspectrum's is


@dataclass(frozen=True)
class FolderKind:
    """A kind of output folder: how it is recognised, and what it may hold.

    Attributes
    ----------
    what
        Its name in messages (``"run"``, ``"chart"``).
    command
        The command that writes it (``"railspectrum run"``).
    manifest_name
        The file whose JSON holds ``"manifest": {"files": {NAME: SHA256, ...}}`` (every
        other file of the folder; the manifest file itself is not listed).
    legacy_files, legacy_dirs
        What a folder written by the previous version (without a manifest) may hold: file
        names, and per subfolder a pattern of file names.
    legacy_keys
        Keys whose presence in the manifest file's JSON marks a folder of the previous
        version (empty: the previous version is recognised by its file names alone).
    tag
        The manifest document's ``"kind"`` where folders of several kinds share a manifest
        file name (``manifest.json``: ``"chart"``, ``"tools"``); ``None``: any.
    """

    what: str
    command: str
    manifest_name: str
    legacy_files: frozenset[str]
    legacy_dirs: dict[str, re.Pattern[str]] = field(default_factory=dict)
    legacy_keys: tuple[str, ...] = ()
    tag: str | None = None


#: A folder of ``railspectrum run``: ``summary.json`` holds the manifest.
RUN_FOLDER = FolderKind(
    "run", "railspectrum run", "summary.json",
    frozenset({"spectrum.csv", "positions.parquet", "summary.json", "chart.csv", "chart.png",
               "report.html", "explorer.html"}),
    {"figures": re.compile(r"^fig[0-9]+[a-z]?\.(png|svg)$")},
    ("machine", "settings", "results"),
)
#: A folder of ``railspectrum chart``: ``manifest.json`` holds the manifest.
CHART_FOLDER = FolderKind("chart", "railspectrum chart", "manifest.json",
                          frozenset({"chart.csv", "chart.png"}), tag="chart")
#: A folder of ``railspectrum tools``: ``manifest.json`` (``"kind": "tools"``) holds the
#: manifest. It had no previous version.
TOOLS_FOLDER = FolderKind("tools", "railspectrum tools", "manifest.json", frozenset(),
                          tag="tools")
#: A folder of ``railspectrum study``: ``manifest.json`` (``"kind": "study"``) holds the
#: manifest; the previous version wrote study.parquet, study.nc and study.html alone.
STUDY_FOLDER = FolderKind("study", "railspectrum study", "manifest.json",
                          frozenset({"study.parquet", "study.nc", "study.html"}), tag="study")
#: A folder of ``railspectrum calibrate``: ``manifest.json`` (``"kind": "calibration"``)
#: holds the manifest. It had no previous version.
CALIBRATION_FOLDER = FolderKind("calibration", "railspectrum calibrate", "manifest.json",
                                frozenset(), tag="calibration")
#: A folder of ``railspectrum replay``: ``summary.json`` (``"kind": "replay"``) holds the
#: manifest. It had no previous version.
REPLAY_FOLDER = FolderKind("replay", "railspectrum replay", "summary.json", frozenset(),
                           tag="replay")
#: In the order they are recognised: a replay's summary.json before a run's (whose kind
#: takes any summary.json with a manifest).
_KINDS = (REPLAY_FOLDER, RUN_FOLDER, CHART_FOLDER, TOOLS_FOLDER, STUDY_FOLDER,
          CALIBRATION_FOLDER)
#: Staging folders of the previous version, inside its output folder.
_OLD_STAGING = re.compile(r"^\.railspectrum-[A-Za-z0-9_]{8}$")
#: The largest manifest file read, bytes.
_MAX_MANIFEST_BYTES = 256 << 20


def _read_json(path: Path) -> Any:
    """The JSON document of a file, or ``None`` if it is missing or not one (an error in
    reading it is raised: it says nothing about whose the folder is)."""
    try:
        st = path.lstat()
    except (FileNotFoundError, NotADirectoryError):
        return None
    if not stat.S_ISREG(st.st_mode) or st.st_size > _MAX_MANIFEST_BYTES:
        return None
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except (ValueError, RecursionError):
        return None


def _manifest_files(doc: Any) -> set[str] | None:
    """The file names of a manifest document, or ``None`` if it has none."""
    if not isinstance(doc, dict):
        return None
    manifest = doc.get("manifest")
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(files, dict) or not all(isinstance(k, str) for k in files):
        return None
    return set(files)


def _kind_of(folder: Path) -> tuple[FolderKind, set[str] | None] | None:
    """The kind of a non-empty folder of railspectrum's and its manifest (``None``: legacy).

    ``None`` when it is not a folder of railspectrum's at all.
    """
    for kind in _KINDS:
        doc = _read_json(folder / kind.manifest_name)
        if doc is None:
            continue
        files = _manifest_files(doc)
        if files is not None and (kind.tag is None or doc.get("kind") == kind.tag):
            return kind, files
        if kind.legacy_keys and isinstance(doc, dict) and \
                all(k in doc for k in kind.legacy_keys):
            return kind, None
    names = set(os.listdir(folder))
    # A study folder of the previous version: its files, study.parquet among them.
    if "study.parquet" in names and names <= STUDY_FOLDER.legacy_files:
        return STUDY_FOLDER, None
    # A chart folder of the previous version: nothing but chart.csv and chart.png.
    if names and "summary.json" not in names and any(
            n in CHART_FOLDER.legacy_files for n in names):
        return CHART_FOLDER, None
    return None


def _foreign_entry(folder: Path, kind: FolderKind, manifest: set[str] | None) -> str | None:
    """The first entry (relative path) of ``folder`` that is not the output's, or ``None``."""
    if manifest is not None:
        files = manifest | {kind.manifest_name}
        dirs = {"/".join(f.split("/")[:i]) for f in files for i in range(1, f.count("/") + 1)}
    else:
        files = set(kind.legacy_files)
        dirs = set(kind.legacy_dirs)

    def walk(rel: str) -> str | None:
        with os.scandir(folder / rel if rel else folder) as entries:
            for entry in sorted(entries, key=lambda e: e.name):
                name = f"{rel}/{entry.name}" if rel else entry.name
                if entry.is_dir(follow_symlinks=False):
                    if name in dirs:
                        found = walk(name)
                        if found:
                            return found
                        continue
                    if not rel and _OLD_STAGING.match(entry.name) and manifest is None:
                        continue  # the previous version's staging: its own leftovers
                    return name + "/"
                if not entry.is_file(follow_symlinks=False):
                    return name
                if name in files or (not rel and _PART.match(entry.name)):
                    continue
                pattern = kind.legacy_dirs.get(rel) if manifest is None else None
                if pattern is not None and (pattern.match(entry.name) or
                                            _PART.match(entry.name)):
                    continue
                return name
        return None

    return walk("")


def _check_replaceable(folder: Path, shown: str, kind: FolderKind) -> None:
    """Refuse a folder that is not empty and not a complete output of ``kind`` alone."""
    try:
        st = folder.lstat()
    except FileNotFoundError:
        return
    if not stat.S_ISDIR(st.st_mode):
        raise OutputRefused(shown, "exists and is not a folder")
    with os.scandir(folder) as it:
        if next(it, None) is None:
            return  # empty
    found = _kind_of(folder)
    if found is None:
        raise OutputRefused(shown, f"is not empty and is not a folder of {kind.command} (it "
                                   f"has no {kind.manifest_name} of one); railspectrum "
                                   f"replaces its output folder as a whole, so give a new or "
                                   f"empty folder")
    other, manifest = found
    if other is CHART_FOLDER and manifest is None and kind is RUN_FOLDER:
        other = RUN_FOLDER  # the previous version wrote charts into the run's folder
    if other is not kind:
        raise OutputRefused(shown, f"is a folder of {other.command}, not of {kind.command}; "
                                   f"give another folder")
    foreign = _foreign_entry(folder, kind, manifest)
    if foreign is not None:
        raise OutputRefused(shown, f"holds {foreign}, which is not a file of the {kind.what} "
                                   f"written there; railspectrum replaces the folder as a "
                                   f"whole and will not delete it: move it elsewhere or give "
                                   f"another folder")


# --------------------------------------------------------------------------------------
# The exchange rename


#: ``renameat2`` flags and the "current directory" descriptor (linux/fs.h, fcntl.h).
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
_NO_EXCHANGE = frozenset({errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP,
                          errno.EXDEV})


@functools.cache  # looked up once, when first needed
def _libc_renameat2() -> Any:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


class _ExchangeUnavailable(Exception):
    """The exchange rename is not available here (then the folder is renamed aside)."""


def exchange(a: str | Path, b: str | Path) -> None:
    """Swap two paths in one step (``renameat2(..., RENAME_EXCHANGE)``).

    Raises
    ------
    OSError
        As the system call fails.
    _ExchangeUnavailable
        If the system or the file system has no exchange rename.
    """
    renameat2 = _libc_renameat2()
    if renameat2 is None:
        raise _ExchangeUnavailable
    rc = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc != 0:
        code = ctypes.get_errno()
        if code in _NO_EXCHANGE:
            raise _ExchangeUnavailable
        raise OSError(code, os.strerror(code), str(a), None, str(b))


# --------------------------------------------------------------------------------------
# The lock


def _lock(path: Path, shown: str) -> int | None:
    """Lock ``path`` (created if missing) for this process; its pid goes into it."""
    if fcntl is None:  # pragma: no cover - not POSIX
        return None
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            holder = _lock_holder(path)
            raise OutputBusy(shown, f"another railspectrum ({holder}) is writing this folder; "
                                    f"wait for it to end or stop it") from None
        except BaseException:
            os.close(fd)
            raise
        try:
            now = path.stat()
        except FileNotFoundError:
            now = None
        st = os.fstat(fd)
        if now is None or (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
            os.close(fd)  # removed by the process that held it: lock the new one
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        STATE.lock_fds.add(fd)  # closed in a forked child (ProcessState.forked)
        return fd


def _lock_holder(path: Path) -> str:
    try:
        text = path.read_text(encoding="ascii", errors="replace")[:32].strip()
    except OSError:
        text = ""
    return f"pid {text}" if text.isdigit() else "pid unknown"


@contextlib.contextmanager
def folder_lock(folder: str | Path) -> Iterator[None]:
    """Hold the lock of ``folder`` (the one :class:`StagedOutput` takes) while the block
    runs: another railspectrum process writing it is refused (:class:`OutputBusy`), and
    while it is held so is every other.

    For a folder that is not replaced as a whole (a study's parts folder).
    """
    target = Path(os.path.realpath(folder))
    path = target.parent / f".{_tag(target.name)}.railspectrum-lock"
    fd: int | None = None
    try:
        with signals_held():  # never a lock file this process made and does not know of
            fd = _lock(path, str(folder))
        yield
    finally:
        _unlock(path, fd)


def _unlock(path: Path, fd: int | None) -> None:
    if fd is None:
        return
    with contextlib.suppress(OSError):
        os.unlink(path)
    STATE.lock_fds.discard(fd)
    with contextlib.suppress(OSError):
        os.close(fd)


# --------------------------------------------------------------------------------------
# The staged folder


def _tag(name: str) -> str:
    """The folder's name in the names of its staging folder and lock (not too long)."""
    if len(name.encode()) <= _MAX_TAG:
        return name
    digest = hashlib.sha256(name.encode()).hexdigest()[:16]
    return f"{name.encode()[:60].decode(errors='ignore')}-{digest}"


def _remove_staging(root: Path) -> bool:
    """Remove a staging folder, its marker last and only once all else is gone: stopped at
    any moment, what is left still has its marker, or is empty (and so is still recognised
    as railspectrum's). A folder in it that cannot be written (a read-only previous output,
    mode 0555) is made writable to be removed. Whether it is all gone."""
    try:
        with os.scandir(root) as it:
            entries = [e for e in it if e.name != MARKER_NAME]
        for entry in entries:
            if entry.is_dir(follow_symlinks=False):
                _remove_tree(Path(entry.path))
            else:
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
        if set(os.listdir(root)) - {MARKER_NAME}:
            return False  # not all gone: the marker stays, for the next run
        with contextlib.suppress(FileNotFoundError):
            os.unlink(root / MARKER_NAME)
        os.rmdir(root)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    return True


def _remove_tree(path: Path) -> None:
    """Remove a folder and all in it; its folders that cannot be written are made writable
    (by their owner) first. What cannot be removed all the same is left."""
    shutil.rmtree(path, ignore_errors=True)
    if not os.path.lexists(path):
        return
    for top, dirs, _ in os.walk(path):
        for d in [top, *(os.path.join(top, d) for d in dirs)]:
            with contextlib.suppress(OSError):
                st = os.lstat(d)
                if stat.S_ISDIR(st.st_mode) and stat.S_IMODE(st.st_mode) & 0o700 != 0o700:
                    os.chmod(d, stat.S_IMODE(st.st_mode) | 0o700)
    shutil.rmtree(path, ignore_errors=True)


def _is_mount_point(folder: Path) -> bool:
    """Whether ``folder`` is a mount point: its device differs from its parent's, or (a
    bind mount of a folder of the same file system) the system lists it as one
    (``/proc/self/mountinfo``)."""
    st, up = os.stat(folder), os.stat(folder.parent)
    if st.st_dev != up.st_dev or st.st_ino == up.st_ino:
        return True
    return str(folder) in _mount_points()


def _mount_points() -> set[str]:
    """The mount points the system lists (Linux ``/proc/self/mountinfo``; elsewhere none)."""
    try:
        with open("/proc/self/mountinfo", "rb") as f:
            text = f.read(_MAX_MOUNTINFO_BYTES).decode("utf-8", "surrogateescape")
    except OSError:
        return set()
    points = set()
    for line in text.splitlines():
        fields = line.split(" ")
        if len(fields) > 4:  # the fifth field, its spaces and the like written \\ooo
            points.add(re.sub(r"\\([0-7]{3})", lambda m: chr(int(m[1], 8)), fields[4]))
    return points


#: The most of ``/proc/self/mountinfo`` read, bytes.
_MAX_MOUNTINFO_BYTES = 16 << 20


def _read_only_part(folder: Path) -> str | None:
    """The first folder in ``folder`` (itself: ``""``) this process may not write, whose
    files it could therefore not remove: ``None`` if there is none."""
    effective = os.access in os.supports_effective_ids  # as the system will judge

    def writable(path: str | Path) -> bool:
        return os.access(path, os.W_OK | os.X_OK, effective_ids=effective)

    if not writable(folder):
        return ""
    for top, dirs, _ in os.walk(folder):
        dirs.sort()
        for d in dirs:
            path = os.path.join(top, d)
            if not os.path.islink(path) and not writable(path):
                return os.path.relpath(path, folder)
    return None


def _identity(st: os.stat_result) -> tuple[int, ...]:
    """What changes when a file is written: its device, inode, size and modification time."""
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _fsync(path: Path, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class StagedOutput:
    """A new output folder built beside ``out_dir`` and swapped in by :meth:`commit`.

    Use as a context manager. On entry the folder is checked (it must be missing, empty, or
    a complete output of ``kind`` that holds nothing else), locked against other
    railspectrum processes, and what killed runs left beside it is removed. Files are
    written into :attr:`stage` (paths from :meth:`path`); :meth:`commit` swaps the new
    folder in as a whole. On an exception or an interrupt before the commit the staging is
    removed and ``out_dir`` is left exactly as it was (a folder that had to be created is
    not created).

    Parameters
    ----------
    out_dir
        The output folder. A symbolic link to a folder stands for that folder.
    kind
        What the folder is (:data:`RUN_FOLDER`, :data:`CHART_FOLDER`).
    needed_bytes
        An estimate of the space the output needs, bytes, for the message of a full disk.

    Raises
    ------
    OutputRefused
        If the folder may not be replaced: it is not empty and not an output of ``kind``,
        it holds a file that is not the output's, it is a file, a dangling symbolic link, a
        mount point, the current folder (or contains it), or the root.
    OutputBusy
        If another railspectrum process is writing it.
    OSError
        If the folder's parent cannot be written (named by the folder's path).
    """

    def __init__(self, out_dir: str | Path, *, kind: FolderKind = RUN_FOLDER,
                 needed_bytes: int | None = None) -> None:
        self.out_dir = Path(out_dir)
        self.kind = kind
        self.needed_bytes = needed_bytes
        self.written: list[Path] = []
        self.committed = False
        self._shown = str(out_dir)
        self._lock_fd: int | None = None
        self._created: list[Path] = []
        self._root: Path | None = None
        self._digests: dict[str, tuple[tuple[int, ...], str]] = {}
        try:
            self._enter()
        except BaseException as exc:
            self._cleanup()
            if isinstance(exc, OSError):
                raise self._user_error(exc) from None
            raise

    # The folder's real place ---------------------------------------------------------

    def _resolve(self) -> Path:
        out = self.out_dir
        if out.is_symlink():
            if not out.exists():
                raise OutputRefused(self._shown, f"is a symbolic link to {os.readlink(out)}, "
                                                 f"which does not exist")
            if not out.is_dir():
                raise OutputRefused(self._shown, "exists and is not a folder")
        target = Path(os.path.realpath(out))
        if target.parent == target:
            raise OutputRefused(self._shown, "cannot be replaced as a whole (it has no parent "
                                             "folder)")
        cwd = Path(os.path.realpath(os.getcwd()))
        if cwd == target or target in cwd.parents:
            raise OutputRefused(self._shown, "is the current folder or contains it; "
                                             "railspectrum replaces its output folder as a "
                                             "whole, so run it from outside or give another "
                                             "folder")
        if target.exists() and not target.is_dir():
            raise OutputRefused(self._shown, "exists and is not a folder")
        return target

    def _enter(self) -> None:
        self.target = self._resolve()
        parent = self.target.parent
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        for d in reversed(missing):
            os.mkdir(d)
            self._created.append(d)
        if self.target.is_dir() and _is_mount_point(self.target):
            raise OutputRefused(self._shown, "is a mount point, which cannot be replaced as a "
                                             "whole; give a folder inside it")
        tag = _tag(self.target.name)
        self._lock_path = parent / f".{tag}.railspectrum-lock"
        self._prefix = f".{tag}.railspectrum-new-"
        with signals_held():  # never a lock file this process made and does not know of
            self._lock_fd = _lock(self._lock_path, self._shown)
        self._remove_leftovers()
        _check_replaceable(self.target, self._shown, self.kind)
        if self.target.is_dir():
            locked = _read_only_part(self.target)
            if locked is not None:
                what = "is read-only" if not locked else f"holds {locked}/, which is read-only"
                raise OutputRefused(self._shown, f"{what}, so railspectrum cannot replace it "
                                                 f"as a whole; make it writable (chmod -R u+w) "
                                                 f"or give another folder")
        with signals_held():  # never a staging folder without its marker
            self._root = Path(tempfile.mkdtemp(prefix=self._prefix, dir=parent))
            (self._root / MARKER_NAME).write_text(f"{_MARKER_TEXT}\nfor {self.target}\n"
                                                  f"pid {os.getpid()}\n", encoding="utf-8")
        self._root_path = self._root  # for messages, after it is gone
        self.stage = self._root / _TREE
        os.mkdir(self.stage)

    def _remove_leftovers(self) -> None:
        """Remove the staging of killed runs into this folder (and restore a folder renamed
        aside by an interrupted fallback swap)."""
        parent = self.target.parent
        for entry in os.scandir(parent):
            if not entry.name.startswith(self._prefix) or \
                    not entry.is_dir(follow_symlinks=False):
                continue
            root = Path(entry.path)
            marker = root / MARKER_NAME
            if marker.is_file():
                try:
                    ours = marker.read_text(encoding="utf-8").startswith(_MARKER_TEXT)
                except (OSError, UnicodeDecodeError):
                    ours = False
            else:
                ours = not any(root.iterdir())  # killed before its marker was written
            if not ours:
                continue
            old = root / _OLD
            if old.is_dir() and not os.path.lexists(self.target):
                os.rename(old, self.target)  # the previous output, back in its place
            _remove_staging(root)

    # Writing ---------------------------------------------------------------------------

    def scratch(self, name: str) -> Path:
        """A folder for temporary files of the work (never part of the output), removed
        with the staging: ``name`` inside the staging folder, beside :attr:`stage`."""
        assert self._root is not None
        p = self._root / name
        p.mkdir(exist_ok=True)
        return p

    def path(self, name: str) -> Path:
        """Where to write output ``name`` (a relative path) while staging."""
        p = self.stage / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def files(self) -> list[str]:
        """The staged files, as relative paths (``/``-separated), sorted."""
        return sorted(p.relative_to(self.stage).as_posix() for p in self.stage.rglob("*")
                      if p.is_file())

    def record_sha256(self, name: str, sha256: str) -> None:
        """Give the sha256 of staged file ``name`` (a relative path), taken as it was
        written (:class:`FileDigest`), so that :meth:`manifest` need not read it again.

        The digest stands for the file as it is now (its size, modification time and
        inode); if the file changes after this, :meth:`manifest` reads it again.
        """
        self._digests[name] = (_identity(os.stat(self.stage / name)), sha256)

    def manifest(self) -> dict[str, str]:
        """sha256 of every staged file but the manifest file itself: ``{name: sha256}``
        (those given by :meth:`record_sha256`, if unchanged since, without reading them)."""
        return {rel: self._sha256(rel) for rel in self.files()
                if rel != self.kind.manifest_name}

    def _sha256(self, rel: str) -> str:
        path = self.stage / rel
        known = self._digests.get(rel)
        if known is not None and known[0] == _identity(os.stat(path)):
            return known[1]
        return file_sha256(path)

    # The swap --------------------------------------------------------------------------

    def commit(self) -> list[Path]:
        """Swap the staged folder in as the output folder; return its files' paths.

        The files and folders are flushed to disk first; the swap is one exchange rename,
        during which SIGINT, SIGTERM and SIGHUP are held. The old folder is then removed.
        """
        try:
            return self._commit()
        except OSError as exc:
            raise self._user_error(exc) from None

    def _commit(self) -> list[Path]:
        rels = self.files()
        for rel in rels:
            _fsync(self.stage / rel)
        for d in sorted({(self.stage / rel).parent for rel in rels} | {self.stage}):
            _fsync(d, directory=True)
        _check_replaceable(self.target, self._shown, self.kind)  # once more, just before
        try:  # the new folder gets the old one's permissions
            os.chmod(self.stage, stat.S_IMODE(os.stat(self.target).st_mode))
        except FileNotFoundError:
            pass
        assert self._root is not None
        with signals_held():
            # The last moment a commit can be refused: a signal received whose interrupt a
            # library swallowed on its way (a run interrupted never replaces its folder as
            # if it had not been).
            raise_if_lost()
            try:
                exchange(self.stage, self.target)
            except FileNotFoundError:  # no folder yet
                os.rename(self.stage, self.target)
            except _ExchangeUnavailable:
                self._swap_aside()
            self.committed = True
            STATE.committed.append(self.out_dir)
            self.written = [self.out_dir / rel for rel in rels]
            root, self._root = self._root, None
            with contextlib.suppress(OSError):
                _fsync(self.target.parent, directory=True)
            # The old folder, removed before a signal held meanwhile ends the command; what
            # cannot be removed is said (left_behind) and removed by the next run.
            if not _remove_staging(root):
                STATE.left_behind.append((self.out_dir, root))
        return self.written

    def _swap_aside(self) -> None:
        """Without an exchange rename: the old folder aside, the new one in its place."""
        assert self._root is not None
        old = self._root / _OLD
        try:
            os.rename(self.target, old)
        except FileNotFoundError:  # no folder yet
            os.rename(self.stage, self.target)
            return
        try:
            os.rename(self.stage, self.target)
        except BaseException:
            os.rename(old, self.target)
            raise

    # The end ---------------------------------------------------------------------------

    def __enter__(self) -> StagedOutput:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:
        self._cleanup()
        if isinstance(exc, OSError):
            mapped = self._user_error(exc)
            if mapped is not exc:
                raise mapped from None

    def _cleanup(self) -> None:
        """Remove the staging and the folders made for it, and unlock; never raises an
        :class:`OSError` (what cannot be removed now carries its marker: the next run into
        this folder removes it)."""
        try:
            if self._root is not None:
                root, self._root = self._root, None
                with signals_held():  # removed whole, whatever signal comes meanwhile
                    _remove_staging(root)
        finally:
            if self._lock_fd is not None:
                fd, self._lock_fd = self._lock_fd, None
                _unlock(self._lock_path, fd)
        for d in reversed(self._created):
            with contextlib.suppress(OSError):
                d.rmdir()  # only if still empty (and never a folder the output is in)
        self._created = []

    def _user_error(self, exc: OSError) -> OSError:
        """``exc`` naming the user's paths: staged files as their final names in the folder."""
        root = getattr(self, "_root_path", None)
        stage = getattr(self, "stage", None)
        target = getattr(self, "target", None)
        lock = getattr(self, "_lock_path", None)
        prefix = getattr(self, "_prefix", None)

        def rename(name: str) -> str:
            p = Path(name)
            if stage is not None:
                with contextlib.suppress(ValueError):
                    rel = p.relative_to(stage).as_posix()
                    return str(self.out_dir / _user_name(rel)) if rel != "." else self._shown
            if root is not None and (p == root or root in p.parents):
                return self._shown
            if target is not None and (p == lock or (prefix and p.parent == target.parent
                                                     and p.name.startswith(prefix))):
                return self._shown
            if target is not None and p == target:
                return self._shown
            return name

        out = _renamed(exc, rename)
        if _is_disk_full(exc):
            out = OSError(errno.ENOSPC, self._disk_full_reason(), self._shown)
        return out

    def _disk_full_reason(self) -> str:
        need = f"; the {self.kind.what} needs about {format_bytes(self.needed_bytes)}" \
            if self.needed_bytes else ""
        free = ""
        with contextlib.suppress(OSError, AttributeError):
            where = getattr(self, "target", self.out_dir).parent
            st = os.statvfs(where)
            free = f", {format_bytes(st.f_bavail * st.f_frsize)} free there"
        return f"No space left on device{need}{free}"


def _is_disk_full(exc: OSError) -> bool:
    return exc.errno == errno.ENOSPC or "[errno 28]" in str(exc).lower()
