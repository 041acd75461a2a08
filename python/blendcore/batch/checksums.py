"""SHA-256 checksums of a batch's outputs: a file's bytes, or a folder's files (an OBJ-folder rig)
by name and bytes, so a resumed batch can tell a complete output from a missing or changed one."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Optional, Union


def sha256(path: Union[str, Path]) -> Optional[str]:
    """The hex SHA-256 of a file, or of a folder's visible files (sorted by name, each name and
    its bytes hashed in turn); None when ``path`` does not exist."""
    path = Path(path)
    digest = hashlib.sha256()
    if path.is_file():
        _add_file(digest, path)
        return digest.hexdigest()
    if path.is_dir():
        for item in sorted(p for p in path.iterdir() if p.is_file() and not p.name.startswith(".")):
            digest.update(item.name.encode("utf-8") + b"\0")
            _add_file(digest, item)
        return digest.hexdigest()
    return None


def _add_file(digest, path: Path) -> None:
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
