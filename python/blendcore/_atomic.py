"""Atomic file writes: data goes to a temporary file beside the target, which is renamed over
the target only once it is complete, so a failed or interrupted write never leaves a partial
file (and never damages an existing one)."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import AbstractSet, Iterator, Optional, Union

PathLike = Union[str, "os.PathLike[str]"]


@contextlib.contextmanager
def atomic_path(target: PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``target`` (same folder, same suffix, so tools that pick
    a format by extension still work); on normal exit it is renamed over ``target``
    (``os.replace``), on an exception it is removed and the exception propagates."""
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"{target}: the folder {folder} does not exist")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp creates the file with mode 0600; give it the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_bytes_atomic(target: PathLike, data: Union[bytes, bytearray, memoryview]) -> None:
    """Write ``data`` to ``target`` atomically (see :func:`atomic_path`), fsync'd before the rename."""
    with atomic_path(target) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def write_text_atomic(target: PathLike, text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends as given) to ``target`` atomically."""
    write_bytes_atomic(target, text.encode("utf-8"))


@contextlib.contextmanager
def atomic_folder(target: PathLike) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; files written into it are moved into
    ``target`` (created if missing) on normal exit, each with an atomic rename, so every file
    in ``target`` is either its old version or its complete new one. On an exception the
    temporary folder is removed and ``target`` is untouched."""
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{target}: the folder {parent} does not exist")
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
    try:
        yield tmp
        if not target.exists():
            os.replace(tmp, target)  # the whole folder appears at once
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(target, 0o777 & ~umask)
            return
        if not target.is_dir():
            raise NotADirectoryError(f"{target}: exists and is not a folder")
        for item in sorted(tmp.iterdir()):
            os.replace(item, target / item.name)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


#: A temporary name of :func:`atomic_path` (``.{stem}.XXXXXXXX.tmp{suffix}``) or of
#: :func:`atomic_folder` (``.{name}.XXXXXXXX.tmp``): ``tempfile``'s eight random characters.
_TEMPORARY = re.compile(r"^\.(?P<stem>.+)\.[a-z0-9_]{8}\.tmp(?P<suffix>\.[^.]+)?$")


def temporary_target(name: str) -> Optional[str]:
    """The name of the file or folder that the temporary ``name`` (made by :func:`atomic_path`
    or :func:`atomic_folder`) was to become, or None when ``name`` is no such temporary."""
    match = _TEMPORARY.match(name)
    if match is None:
        return None
    return match.group("stem") + (match.group("suffix") or "")


def remove_temporaries(folder: PathLike, targets: AbstractSet[str]) -> int:
    """Removes from ``folder`` the temporaries of writes to the names in ``targets`` that never
    finished: a process killed in the middle of one (out of memory, a crash, a cluster taking a
    worker back) cannot remove its own. Call it only when nothing is writing those targets any
    more. Returns how many it removed."""
    removed = 0
    with os.scandir(folder) as entries:
        for entry in entries:
            if temporary_target(entry.name) not in targets:
                continue
            with contextlib.suppress(OSError):
                if entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(entry.path)
                else:
                    os.unlink(entry.path)
                removed += 1
    return removed
