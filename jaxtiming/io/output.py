"""Output of long runs: the rules every command that writes results follows (``sweep``, the array
sweep, ``paper``, ``impact``).

* **Checked before any compute**: :func:`check_output_file` / :func:`check_output_dir` — the
  path is not the wrong kind of thing (a directory where a file is wanted, a file where a
  directory is), it exists or can be created, and its directory is writable.
* **One run per output**: :func:`output_lock` — a lock file (``PATH.lock``, or ``DIR/.lock`` for a
  directory) holding the pid and host of the run, locked with ``flock`` for as long as the run
  lasts.  A second run on the same output refuses with one line naming the first; a lock left
  by a run that died (the kernel releases its ``flock``) is taken over, with a warning.
* **Whole files or none**: :func:`atomic_write` writes through a temporary name
  (``NAME.tmp.EXT``) renamed into place; on any error the temporary file is removed, and a full
  disk (``ENOSPC``/``EDQUOT``, also when h5py or h5netcdf wrap it) becomes one
  :class:`DiskFullError` line.  :func:`on_disk_full` does the same for a block of code.
* **Checkpoint parts that cannot lie**: :func:`save_checked_npz` stores with the arrays a SHA-256
  of their bytes and of the part's metadata, and the fingerprint (hash of configuration, seed and
  inputs) of the run that made it; :func:`load_checked_npz` raises :class:`DamagedPartError`
  for a part that is truncated, corrupted, foreign (another fingerprint) or misplaced (another
  task), which the caller discards, recomputes and reports.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import pathlib
import socket
import time
import warnings
import zipfile
import zlib

import numpy as np

from jaxtiming.errors import JaxtimingError

__all__ = ["check_output_file", "check_output_dir", "output_lock", "lock_path", "atomic_write", "save_figure",
           "atomic_write_text", "on_disk_full", "is_disk_full", "DiskFullError", "save_checked_npz",
           "load_checked_npz", "DamagedPartError", "tmp_path_for"]

#: errno values of a full disk: no space left, quota exceeded
DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)
#: the key of the metadata entry of a checked ``.npz`` file
META_KEY = "__meta__"


def _prefix(path, option):
    return f"{option} {path}" if option else f"{path}"


def check_output_file(path, suffixes=(), *, option: str | None = None) -> str:
    """``path`` as an output file: not a directory, in an existing writable directory, with one of
    ``suffixes`` when given.  Returns the path as a string; raises a one-line
    :class:`~jaxtiming.errors.JaxtimingError` naming it (prefixed by ``option``, e.g. ``-o``)."""
    p = os.fspath(path)
    where = _prefix(p, option)
    if suffixes and not p.endswith(tuple(suffixes)):
        raise JaxtimingError(f"{where}: the file name must end in {' or '.join(suffixes)}")
    if os.path.isdir(p):
        raise JaxtimingError(f"{where}: is a directory; give a file name")
    parent = os.path.dirname(os.path.abspath(p))
    if os.path.exists(parent) and not os.path.isdir(parent):
        raise JaxtimingError(f"{where}: {parent} is a file, not a directory")
    if not os.path.isdir(parent):
        raise JaxtimingError(f"{where}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise JaxtimingError(f"{where}: directory {parent} is not writable")
    return p


def check_output_dir(path, *, option: str | None = None) -> pathlib.Path:
    """``path`` as an output directory: an existing writable directory, or one that can be created
    (its nearest existing ancestor is a writable directory).  Nothing is created.  Returns the
    path; raises a one-line :class:`~jaxtiming.errors.JaxtimingError` naming it."""
    p = pathlib.Path(path)
    where = _prefix(p, option)
    if p.exists():
        if not p.is_dir():
            raise JaxtimingError(f"{where}: is a file, not a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise JaxtimingError(f"{where}: directory is not writable")
        return p
    anc = p.absolute().parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise JaxtimingError(f"{where}: cannot be created: {anc} is a file, not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise JaxtimingError(f"{where}: cannot be created: {anc} is not writable")
    return p


# ---------------------------------------------------------------------------------------- lock

def lock_path(path) -> pathlib.Path:
    """The lock file of an output: ``DIR/.lock`` for an existing directory, else ``PATH.lock``."""
    p = pathlib.Path(path)
    return p / ".lock" if p.is_dir() else p.with_name(p.name + ".lock")


def _holder(fd) -> dict:
    try:
        return json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        return {}


def _describe(h: dict) -> str:
    if not h:
        return "holder unknown"
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(h["started"])) if "started" in h else "?"
    return f"pid {h.get('pid', '?')} on {h.get('host', '?')}, started {since}"


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, ValueError, TypeError, OverflowError):
        return True                         # exists (another user's) or unreadable: assume live
    return True


def _acquire(path, lock):
    for _ in range(10):                     # retried only when the file was replaced under us
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise JaxtimingError(f"{lock}: cannot create the lock file ({e.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            h = _holder(fd)
            os.close(fd)
            raise JaxtimingError(f"{path}: another run is writing this output ({_describe(h)}); wait for it "
                                 f"to finish or choose another output (lock file {lock})") from None
        except OSError:                     # no flock on this file system: the pid decides
            h = _holder(fd)
            if h and (h.get("host") != socket.gethostname() or _pid_alive(h.get("pid"))) \
                    and h.get("pid") != os.getpid():
                os.close(fd)
                raise JaxtimingError(f"{path}: another run is writing this output ({_describe(h)}); wait "
                                     f"for it to finish, or remove {lock} if it is no longer running") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if not same:                        # the previous holder removed it as we opened it
            os.close(fd)
            continue
        old = _holder(fd)
        if old:
            warnings.warn(f"{lock}: took over the stale lock of a run that is no longer running "
                          f"({_describe(old)})", stacklevel=4)
        info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()})
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, info.encode(), 0)
        except OSError as e:
            with contextlib.suppress(OSError):
                os.unlink(lock)
            os.close(fd)
            if is_disk_full(e):
                raise DiskFullError(lock) from None
            raise JaxtimingError(f"{lock}: cannot write the lock file ({e.strerror})") from None
        return fd
    raise JaxtimingError(f"{lock}: could not take the lock file (it keeps being replaced)")


@contextlib.contextmanager
def output_lock(path):
    """Hold the lock of output ``path`` (a file, or an existing directory) for the ``with`` block.

    Refuses (one-line :class:`~jaxtiming.errors.JaxtimingError`) while another live run holds it;
    takes over, with a warning, a lock file left by a run that has died.  The lock is an
    ``flock`` on the lock file, which the kernel releases when its process ends however it ends,
    so a killed run never blocks the next; the file records the holder's pid, host and start
    time for the message.  Yields the lock file's path; removes it at the end."""
    lock = lock_path(path)
    fd = _acquire(path, lock)
    try:
        yield lock
    finally:
        with contextlib.suppress(OSError):
            if os.path.samestat(os.fstat(fd), os.stat(lock)):
                os.unlink(lock)
        os.close(fd)


# ------------------------------------------------------------------------ whole files, full disk

class DiskFullError(JaxtimingError):
    """A write failed because the disk (or quota) is full; ``path`` is what was being written."""

    def __init__(self, path, note: str = ""):
        self.path, self.note = str(path), note
        super().__init__(f"{path}: no space left on device (disk full or quota exceeded)"
                         + (f"; {note}" if note else ""))

    def __reduce__(self):                   # picklable from a worker process
        return type(self), (self.path, self.note)


def _chain(exc):
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        yield exc
        exc = exc.__cause__ or exc.__context__


def is_disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` or an exception in its chain (``__cause__``/``__context__``) is a full disk:
    an ``OSError`` with errno ENOSPC/EDQUOT, or an error whose message carries one (h5py turns
    HDF5's write failures into ``OSError``s without errno: "... errno = 28, error message = 'No
    space left on device' ...")."""
    texts = [os.strerror(e) for e in DISK_FULL_ERRNOS] + [f"errno = {e}," for e in DISK_FULL_ERRNOS]
    for e in _chain(exc):
        if isinstance(e, DiskFullError) or (isinstance(e, OSError) and e.errno in DISK_FULL_ERRNOS):
            return True
        if isinstance(e, (OSError, RuntimeError, ValueError)) and any(t in str(e) for t in texts):
            return True
    return False


def tmp_path_for(path) -> pathlib.Path:
    """The temporary name :func:`atomic_write` writes ``path`` under: ``NAME.tmp.EXT`` (the
    extension kept, for writers that infer the format from it)."""
    p = pathlib.Path(path)
    return p.with_name(f"{p.stem}.tmp{p.suffix}")


def atomic_write(path, write, *, note="") -> None:
    """Call ``write(tmp)`` to write ``path`` under a temporary name, then rename it into place:
    ``path`` is either the whole new file or untouched.  On any error the temporary file is
    removed; a full disk raises :class:`DiskFullError` (one line; ``note`` — a string or a
    callable giving one — tells the user what was kept)."""
    path = pathlib.Path(path)
    tmp = tmp_path_for(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(e, Exception) and not isinstance(e, DiskFullError) and is_disk_full(e):
            raise DiskFullError(path, note() if callable(note) else note) from e
        raise


def atomic_write_text(path, text: str) -> None:
    """:func:`atomic_write` of a UTF-8 text file."""
    atomic_write(path, lambda tmp: pathlib.Path(tmp).write_text(text, encoding="utf-8"))


@contextlib.contextmanager
def on_disk_full(path, note=""):
    """Turn a full disk raised in the block (however wrapped) into one :class:`DiskFullError`
    line about ``path``, with ``note`` (a string or a callable; added to a DiskFullError that
    has none)."""
    try:
        yield
    except DiskFullError as e:
        if e.note:
            raise
        raise DiskFullError(e.path, note() if callable(note) else note) from e.__cause__
    except Exception as e:
        if is_disk_full(e):
            raise DiskFullError(path, note() if callable(note) else note) from e
        raise


# --------------------------------------------------------------------------- checked .npz parts

class DamagedPartError(JaxtimingError):
    """A checked ``.npz`` file cannot be trusted; ``reason`` says why (truncated or corrupted,
    checksum mismatch, foreign, misplaced)."""

    def __init__(self, path, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{path}: {reason}")

    def __reduce__(self):
        return type(self), (self.path, self.reason)


def _digest(arrays: dict, meta: dict) -> str:
    """SHA-256 of every array (name, dtype, shape, bytes, in name order) and of the metadata."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    h.update(json.dumps(meta, sort_keys=True, default=str).encode())
    return h.hexdigest()


def save_checked_npz(path, arrays: dict, *, fingerprint: str, meta: dict | None = None, note="") -> None:
    """Write ``arrays`` (plain numeric or string arrays) to ``path`` (atomically, see
    :func:`atomic_write`) with a metadata entry: the run's ``fingerprint``, ``meta`` (JSON) and
    the SHA-256 of both and of the arrays."""
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    if META_KEY in arrays:
        raise JaxtimingError(f"{path}: {META_KEY} is reserved")
    m = {"fingerprint": fingerprint, "meta": meta or {}}
    m["sha256"] = _digest(arrays, m)
    buf = np.array(json.dumps(m, sort_keys=True, default=str))

    def write(tmp):
        with open(tmp, "wb") as fh:         # a file object: np.savez adds no ".npz" to the name
            np.savez(fh, **arrays, **{META_KEY: buf})
            fh.flush()
            os.fsync(fh.fileno())

    atomic_write(path, write, note=note)


#: what ``np.load`` and ``zipfile`` raise on a truncated or corrupted ``.npz``: a bad zip directory,
#: local header or CRC (BadZipFile), a damaged ``.npy`` header or short data (ValueError,
#: EOFError, OSError), a damaged compression-method field (NotImplementedError, zlib.error) or
#: flag bits (RuntimeError: "is encrypted"), a damaged name (KeyError).  Found by flipping every
#: byte of a part and truncating it at every length (``tests/montecarlo/test_faults.py`` keeps a sample).
_UNREADABLE = (zipfile.BadZipFile, zlib.error, ValueError, EOFError, OSError, KeyError, NotImplementedError,
               RuntimeError, OverflowError, SyntaxError)


def load_checked_npz(path, *, fingerprint: str, meta: dict | None = None) -> tuple[dict, dict]:
    """Read a file of :func:`save_checked_npz`: ``(arrays, meta)``.  Raises
    :class:`DamagedPartError` when it is truncated or corrupted (unreadable, or its checksum
    does not match), has no checksum, or is foreign (another ``fingerprint``, or entries of
    ``meta`` that differ from the expected ones)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        m = json.loads(str(arrays.pop(META_KEY))) if META_KEY in arrays else None
    except FileNotFoundError:
        raise
    except _UNREADABLE as e:
        raise DamagedPartError(path, f"unreadable, truncated or corrupted ({type(e).__name__})") from None
    if not isinstance(m, dict) or "sha256" not in m:
        raise DamagedPartError(path, "no checksum (not written by this version)")
    got = m.pop("sha256")
    if _digest(arrays, m) != got:
        raise DamagedPartError(path, "corrupted (SHA-256 checksum mismatch)")
    if m.get("fingerprint") != fingerprint:
        raise DamagedPartError(path, "foreign (made by a run with another configuration, seed or inputs)")
    for k, v in (meta or {}).items():
        if json.loads(json.dumps(m["meta"].get(k), default=str)) != json.loads(json.dumps(v, default=str)):
            raise DamagedPartError(path, f"foreign ({k} {m['meta'].get(k)!r}, expected {v!r})")
    return arrays, m["meta"]


def save_figure(fig, out, stem, *, dpi: int = 150, bbox_inches="tight") -> list[str]:
    """Write a matplotlib figure as ``out/stem.png`` (``dpi``) and ``out/stem.pdf``, each whole or
    not at all (:func:`atomic_write`); returns the file names."""
    names = []
    for ext in ("png", "pdf"):
        atomic_write(pathlib.Path(out) / f"{stem}.{ext}",
                     lambda tmp, ext=ext: fig.savefig(tmp, format=ext, dpi=dpi if ext == "png" else None,
                                                      bbox_inches=bbox_inches))
        names.append(f"{stem}.{ext}")
    return names
