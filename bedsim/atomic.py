"""Writing files atomically: write a temporary file in the target's folder, then rename.

A write that is killed or fails part-way leaves nothing at the target path (at most a
hidden ``.<name>.<random>.tmp`` beside it, removed on any Python-level failure), and a
reader never sees a half-written file, because `os.replace` within one folder is atomic.
The file's bytes are flushed to disk before the rename and the folder's entry after it,
so a power loss leaves the old file or the complete new one, never an empty name.
"""

from __future__ import annotations

import os
import re
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bedsim.pause import pause_point

__all__ = ["atomic_output", "write_text_atomic", "temporary_beside", "is_leftover", "remove_leftovers",
           "fsync_folder"]


_TOKEN_HEX = 12
"""Length of the random part of a temporary name (``secrets.token_hex(6)``)."""


def temporary_beside(target: Path, kind: str = "tmp", suffix: str = "") -> Path:
    """A fresh hidden name beside ``target``: ``.<name>.<random>.<kind><suffix>`` (a file
    or folder being built is ``tmp``, one being retired ``old``)."""
    return target.with_name(f".{target.name}.{secrets.token_hex(_TOKEN_HEX // 2)}.{kind}{suffix}")


def is_leftover(path: Path, name: str | None = None) -> bool:
    """Whether ``path`` is a temporary file an atomic write left when its process was
    killed before the rename (``.<name>.<random>.tmp...``); with ``name``, one left by a
    write of that file name only."""
    match = re.fullmatch(rf"\.(.+)\.[0-9a-f]{{{_TOKEN_HEX}}}\.tmp(\..*)?", path.name)
    return match is not None and (name is None or match.group(1) == name)


def remove_leftovers(target: str | os.PathLike[str]) -> None:
    """Remove the temporaries that killed atomic writes of ``target`` left beside it.
    Only for a caller that holds a lock excluding every other writer of ``target``."""
    target = Path(target)
    for entry in target.parent.glob(f".{target.name}.*.tmp*"):
        if is_leftover(entry, target.name):
            entry.unlink(missing_ok=True)


def _fsync_file(path: Path) -> None:
    """Flush a closed file's data to disk so that the rename publishes complete bytes."""
    _fsync(path, os.O_RDONLY)


def _fsync(path: Path, flags: int) -> None:
    """Open ``path`` with ``flags``, fsync it and close it."""
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_folder(folder: Path) -> None:
    """Flush ``folder``'s entries to disk, so that a rename or a new file in it survives
    a power loss (a rename is atomic at once, but durable only once its folder is
    flushed). A file system that cannot flush a folder (some network ones) is let be."""
    try:
        _fsync(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        pass


@contextmanager
def atomic_output(path: str | os.PathLike[str], *, keep_suffix: bool = False,
                  rename_pause: str = "atomic-rename") -> Iterator[Path]:
    """Yield a temporary path beside `path`; on a clean exit rename it onto `path`.

    The body must create and close the file at the yielded path. On any exception the
    temporary file is removed and `path` is left as it was (absent, or the old file).
    keep_suffix: end the temporary name with `path`'s suffix too (``....tmp.gif``), for
    writers that choose the format from the file name. rename_pause: the test-only pause
    point (``bedsim.pause``) just before the rename.
    """
    target = Path(path)
    suffix = target.suffix if keep_suffix else ""
    temporary = temporary_beside(target, suffix=suffix)
    try:
        yield temporary
        _fsync_file(temporary)
        pause_point(rename_pause)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    fsync_folder(target.parent)


def write_text_atomic(path: str | os.PathLike[str], text: str, *, rename_pause: str = "atomic-rename") -> None:
    """Write `text` (UTF-8) to `path` atomically: temporary file in the same folder + rename.
    rename_pause: as for `atomic_output`."""
    with atomic_output(path, rename_pause=rename_pause) as temporary:
        with open(temporary, "x", encoding="utf-8", newline="\n") as handle:
            handle.write(text)
