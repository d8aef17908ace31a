"""Is a run file being written? This process's open files, the superblock flag, the pid.

A file whose writer is still running or was killed keeps HDF5's "open for write" flag (so a
plain, non-SWMR open fails); the writer's pid and host (root attributes ``writer_pid``,
``writer_host``) then tell a running writer from a dead one. The flag is read from the
superblock itself, because in a process that already has the file open HDF5 shares that
handle and a plain open succeeds; and a file this process is writing is known from the
registry that `ballast.RunWriter` keeps here (`mark_writing`, `mark_closed`).
"""
from __future__ import annotations

import os
import socket

from .opening import as_scalar, as_str, open_h5, superblock_flags  # noqa: F401

#: real paths of run files open for writing in this process
_OPEN_FILES: set[str] = set()


def mark_writing(path):
    """Record that this process has opened ``path`` for writing."""
    _OPEN_FILES.add(os.path.realpath(path))


def mark_closed(path):
    """Record that this process has closed ``path`` (no error if it was not recorded)."""
    _OPEN_FILES.discard(os.path.realpath(path))


def written_here(path):
    """True if this process has ``path`` open for writing (a `RunWriter` is attached)."""
    return os.path.realpath(path) in _OPEN_FILES


def write_state(path, f=None):
    """``(state, detail)``: state ``"closed"``, ``"open"`` (a writer is running, or one on
    another host that cannot be checked), ``"crashed"`` (flag set, writer gone) or
    ``"unknown"``; detail a sentence for people. ``f``: the file, if already open (h5py)."""
    path = os.fspath(path)
    if written_here(path):
        return "open", "being written by this process"
    flags = superblock_flags(path)
    if flags is None:       # not a superblock we know: ask HDF5 with a plain open
        import h5py
        try:
            h5py.File(path, "r").close()
            flags = 0
        except OSError as exc:
            msg = str(exc).lower()
            if "already open for write" not in msg and "lock" not in msg:
                return "unknown", f"a plain open fails: {exc}"
            flags = 1
    if not flags & 0b101:
        return "closed", "closed cleanly"
    own = f is None
    if own:
        f = open_h5(path)
    try:
        pid = int(as_scalar(f.attrs.get("writer_pid", -1)))
        host = as_str(f.attrs.get("writer_host", ""))
    finally:
        if own:
            f.close()
    if host == socket.gethostname() and pid > 0:
        try:
            os.kill(pid, 0)
            alive = True
        except ProcessLookupError:
            alive = False
        except PermissionError:
            alive = True
        if alive:
            return "open", f"being written (writer pid {pid})"
        return "crashed", (f"not closed cleanly: writer pid {pid} is gone (killed or crashed); "
                           "every flushed frame is readable with swmr=True")
    return "open", (f"open for write or not closed cleanly (writer pid {pid} on host "
                    f"'{host}'); read it with swmr=True")


def clear_crashed(path):
    """Clear the "open for write" flags a killed writer left in ``path``'s superblock (what
    ``h5clear -s`` does: HDF5's ``clear_status_flags`` file-access property), so the file can
    be opened for writing again, e.g. to add a test description. Refused (`RunFileError`)
    unless `write_state` finds the writer gone: clearing a running writer's flags would let a
    second writer in beside it."""
    import ctypes
    import h5py
    from .errors import RunFileError
    from .opening import _hdf5_library
    path = os.fspath(path)
    state, detail = write_state(path)
    if state != "crashed":
        raise RunFileError(f"run file '{path}' is not a crashed writer's ({state}: {detail}); "
                           "its write flags are left as they are")
    lib = _hdf5_library()
    lib.H5Pset.argtypes = [ctypes.c_int64, ctypes.c_char_p, ctypes.c_void_p]
    lib.H5Pset.restype = ctypes.c_int
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    flag = ctypes.c_bool(True)
    if lib.H5Pset(fapl.id, b"clear_status_flags", ctypes.byref(flag)) < 0:
        raise RunFileError(f"run file '{path}': this HDF5 library cannot clear status flags")
    h5py.h5f.open(os.fsencode(path), h5py.h5f.ACC_RDWR, fapl=fapl).close()
    if superblock_flags(path):
        raise RunFileError(f"run file '{path}': its write flags are still set after clearing")
