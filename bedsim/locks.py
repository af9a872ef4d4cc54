"""Locks that keep two bedsim processes from building or writing the same thing at once.

A lock is ``fcntl.flock`` on a small file (``.bedsim.lock`` in a run or sweep folder,
``.<hash>.nc.lock`` beside a bed in the cache); the file holds the pid of the process
that holds it, for the messages. The kernel releases a flock when its holder exits in
any way (SIGKILL and power loss of the process included), so a lock left by a dead
process is never stale: the next process simply gets it. The holder removes the file
when it lets go (a killed one leaves it, harmless); a process that locked a file
removed meanwhile sees that it is gone and tries again, so two processes never hold
two files of one name.
The file names the holder as ``<pid> on <host>``, since a shared folder may be seen
from several machines.

Over a network file system: Linux clients turn a flock into a lock on the whole file
that the server keeps (NFSv4, or NFSv3 with its lock daemon), so processes on different
machines exclude each other there too, and the lock of a machine that died is dropped
when its lease runs out (NFSv4: 90 s by default). A file system that keeps no locks
(an NFS mount with ``nolock``, some FUSE ones) refuses the flock; bedsim then stops with
one line naming the lock file, since it could not keep two writers apart.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from bedsim import interrupt
from bedsim.errors import BedsimError

__all__ = ["FOLDER_LOCK", "FolderBusyError", "folder_lock", "waiting_lock", "is_lock_file"]

FOLDER_LOCK = ".bedsim.lock"
"""Name of the lock file in a run or sweep folder."""
POLL_S = 0.1
"""How often a waiting process tries the lock again (s)."""


class FolderBusyError(BedsimError):
    """A run or sweep folder is locked by another bedsim process."""


def is_lock_file(path: Path) -> bool:
    """Whether ``path`` is one of bedsim's lock files (left out of folder listings)."""
    return path.name == FOLDER_LOCK or (path.name.startswith(".") and path.name.endswith(".lock"))


_BUSY = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES)
"""What flock (or its network emulation) answers while another process holds the lock."""


def _holder(fd: int) -> str:
    """'process <pid> on <host>' of the lock file open at ``fd``, or 'another process'."""
    try:
        text = os.pread(fd, 256, 0).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    pid, _, host = text.partition(" on ")
    if not pid.isdigit():
        return "another process"
    return f"process {pid} on {host}" if host else f"process {pid}"


def _try_lock(fd: int, path: Path) -> bool:
    """Take the exclusive flock on ``fd`` (the file ``path``) if free; True when taken.
    BedsimError (one line) when the file system keeps no locks."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as error:
        if error.errno in _BUSY:
            return False
        os.close(fd)
        raise BedsimError(f"cannot lock {path}: {error.strerror or error} (the file system keeps "
                          f"no locks, so bedsim cannot keep two writers apart there: use a local "
                          f"folder, or a network mount with locking)") from None
    return True


def _open(path: Path) -> int:
    """Open (create) the lock file at ``path``; BedsimError (one line) when it cannot be."""
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as error:
        raise BedsimError(f"cannot create lock file {path}: {error.strerror or error}") from None


def _mark_held(fd: int) -> None:
    """Write this process's pid and host into the held lock file."""
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()} on {socket.gethostname()}\n".encode(), 0)


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open at ``fd`` (not removed or replaced by
    the holder that released it)."""
    try:
        return os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


@contextmanager
def _held(path: Path, on_busy: Callable[[str, bool], None]) -> Iterator[None]:
    """Hold the lock file ``path`` while inside. While another process holds it,
    ``on_busy(holder, first)`` is called and the lock tried again every POLL_S; on_busy
    may raise instead, to refuse. On leaving, the file is removed, then closed (a
    process that locked it meanwhile sees it gone and tries the new one)."""
    first = True
    while True:
        fd = _open(path)
        if _try_lock(fd, path) and _same_file(fd, path):
            break
        holder = _holder(fd)
        os.close(fd)
        on_busy(holder, first)
        first = False
        time.sleep(POLL_S)
    try:
        _mark_held(fd)
        yield
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)


@contextmanager
def folder_lock(folder: Path, what: str) -> Iterator[None]:
    """Hold the lock of run or sweep ``folder`` (which must exist) while inside; refuse
    (`FolderBusyError`, one line) when another process holds it. what: "run folder",
    "sweep folder"."""

    def refuse(holder: str, first: bool) -> None:
        raise FolderBusyError(f"{what} {folder} is in use by {holder} (a bedsim run or sweep "
                              f"writing there): wait for it to finish, or give another folder")

    with _held(folder / FOLDER_LOCK, refuse):
        yield


@contextmanager
def waiting_lock(path: Path, waiting_message: Callable[[str], str],
                 say: Callable[[str], None]) -> Iterator[None]:
    """Hold the lock file ``path`` while inside, waiting for it when another process
    holds it: then ``say(waiting_message(holder))`` once, one line. A SIGINT or SIGTERM
    while waiting stops the wait (`bedsim.interrupt.Interrupted`)."""

    def wait(holder: str, first: bool) -> None:
        if first:
            say(waiting_message(holder))
        interrupt.check(lambda: f"stopped waiting for {holder} (lock {path}); nothing was stored")

    with _held(path, wait):
        yield
