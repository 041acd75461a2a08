"""The heads of a batch: a folder, a glob, a single mesh, or a manifest (CSV, JSON, JSON Lines)
that lists heads with per-head options, read as a *stream* of :class:`HeadJob` records (a
manifest of a million rows is never held in memory).

A manifest's columns (CSV header) or keys (JSON objects), every one but ``head`` optional:

=================  =========================================================================
``head``           the head's mesh file, relative to the manifest's folder
``id``             the name of its outputs (default: the file's stem); unique in a batch
``units``          the head's unit when its file does not say (``mm``, ``cm``, a number of
                   metres per unit: :func:`blendcore.units.parse_units`)
``landmarks``      named landmarks inline (``nose_tip=4857,chin=966``; JSON: also an object),
                   or a file of ``name index`` lines or bare indices (relative to the manifest)
``correspondence`` a saved correspondence (``.npz``) to reuse instead of fitting one
``parts``          ``NAME=KIND,…`` overriding the classification of the head's parts
``force``          accept a fit that measures poor (``1``/``true``/``yes``)
=================  =========================================================================

A CSV header that names an unknown column, or has no ``head`` column, is a ValueError naming the
file and line 1 (nothing is done). A bad row (a JSON object with an unknown key, a CSV row with
too many fields, an empty ``head``, a duplicate ``id``) is a job whose ``error`` names the file
and line: it becomes a failed row of the report and the others go on. Option *values* (a bad
unit, unreadable landmarks) are parsed by the worker (:func:`parse_options`), whose error is
the head's row too.

A JSON manifest is a list of objects (or ``{"heads": [...]}``), parsed object by object as the
file is read; JSON Lines (``.jsonl``) is one object per line.
"""

from __future__ import annotations

import csv
import glob
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, Iterator, List, Optional, Sequence, Set, TextIO, Tuple, Union

#: mesh files a folder or glob yields as heads
HEAD_SUFFIXES = (".obj", ".ply", ".off", ".stl", ".glb", ".gltf", ".usd", ".usda", ".usdc")
#: manifest files (a head list with per-head options)
MANIFEST_SUFFIXES = (".csv", ".json", ".jsonl")
#: per-head options a manifest may give
OPTION_NAMES = ("units", "landmarks", "correspondence", "parts", "force")
COLUMNS = ("head", "id") + OPTION_NAMES


@dataclass(frozen=True)
class HeadJob:
    """One head of a batch.

    Attributes:
        index: its place in the batch (0, 1, …), in the order the heads were listed.
        id: the name of its outputs (``OUTDIR/<id>.glb`` …).
        head: the mesh file's path (absolute, or as given).
        where: where it was listed (``manifest.csv line 7``, ``folder heads/``, ``glob …``).
        options: the manifest's per-head options, as written (strings, or JSON values).
        base: the folder that relative option paths (landmarks, correspondence) are read from.
        error: why the job cannot be run (a bad manifest row), or None.
    """

    index: int
    id: str
    head: str
    where: str
    options: Dict[str, Any] = field(default_factory=dict)
    base: str = "."
    error: Optional[str] = None


def _is_manifest(path: Path) -> bool:
    return path.suffix.lower() in MANIFEST_SUFFIXES and path.is_file()


def iter_heads(sources: Union[str, Path, Sequence[Union[str, Path]]]) -> Iterator[HeadJob]:
    """The heads that ``sources`` name, streamed: each source a folder (its mesh files, sorted by
    name), a glob pattern (its matches, sorted), a manifest (``.csv``/``.json``/``.jsonl``), or a
    mesh file. A source that names nothing is a job with an error (a missing head), not an
    exception; a malformed manifest header is a ValueError naming the file and line."""
    if isinstance(sources, (str, Path)):
        sources = [sources]
    seen: Set[str] = set()
    index = 0
    for source in sources:
        for job in _iter_source(str(source)):
            problem = job.error
            if problem is None and job.id in seen:
                problem = f"{job.where}: the id {job.id!r} is used twice (give each head its own id)"
            if problem is None:
                seen.add(job.id)
            yield HeadJob(index, job.id, job.head, job.where, job.options, job.base, problem)
            index += 1


def count_heads(sources: Union[str, Path, Sequence[Union[str, Path]]]) -> int:
    """How many jobs :func:`iter_heads` yields (a streamed pass; for a progress bar's total)."""
    return sum(1 for _ in iter_heads(sources))


def _iter_source(source: str) -> Iterator[HeadJob]:
    path = Path(source)
    if path.is_dir():
        names = sorted(e.name for e in os.scandir(path) if e.is_file() and
                       Path(e.name).suffix.lower() in HEAD_SUFFIXES and not e.name.startswith("."))
        for name in names:
            yield _job(str(path / name), f"folder {path}", {}, str(path))
        return
    if _is_manifest(path):
        yield from iter_manifest(path)
        return
    if glob.has_magic(source):
        for match in sorted(glob.glob(source, recursive=True)):
            if Path(match).suffix.lower() in HEAD_SUFFIXES and Path(match).is_file():
                yield _job(match, f"glob {source}", {}, str(Path(match).parent))
        return
    if path.suffix.lower() in MANIFEST_SUFFIXES and not path.exists():
        raise FileNotFoundError(f"{path}: no such manifest")
    # a mesh file (a missing one becomes a failed row, so a list of heads goes on without it)
    yield _job(str(path), "the command line", {}, str(path.parent))


def _job(head: str, where: str, options: Dict[str, Any], base: str, id: Optional[str] = None,
         error: Optional[str] = None) -> HeadJob:
    name = id if id else Path(head).stem
    if error is None and (not name or "/" in name or "\\" in name or name in (".", "..") or name.startswith(".")):
        error = f"{where}: id {name!r} cannot name a file (no slashes, not starting with a dot)"
    return HeadJob(-1, name, head, where, options, base, error)


def iter_manifest(path: Union[str, Path]) -> Iterator[HeadJob]:
    """The heads of one manifest file, streamed (see the module's docstring for its columns)."""
    path = Path(path)
    suffix = path.suffix.lower()
    with open(path, newline="" if suffix == ".csv" else None, encoding="utf-8-sig") as f:
        if suffix == ".csv":
            yield from _csv_jobs(path, f)
        elif suffix == ".jsonl":
            for number, line in enumerate(f, start=1):
                if line.strip():
                    yield _json_job(path, number, line)
        else:
            for number, item in _json_array_items(path, f):
                yield _object_job(path, number, item)


def _csv_jobs(path: Path, f: TextIO) -> Iterator[HeadJob]:
    reader = csv.reader(f)
    header: Optional[List[str]] = None
    for row in reader:
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        header = [c.strip().lower() for c in row]
        break
    if header is None:
        raise ValueError(f"{path} line 1: an empty manifest (expected a header with a 'head' column)")
    unknown = [c for c in header if c not in COLUMNS]
    if unknown or "head" not in header or len(set(header)) != len(header):
        problem = (f"unknown column{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}" if unknown
                   else "no 'head' column" if "head" not in header else "a column named twice")
        raise ValueError(f"{path} line {reader.line_num}: {problem} (columns: {', '.join(COLUMNS)})")
    base = str(path.parent)
    for row in reader:
        where = f"{path} line {reader.line_num}"
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        values = {k: v.strip() for k, v in zip(header, row)}
        error = None
        if len(row) > len(header):
            error = f"{where}: {len(row)} fields, the header has {len(header)}"
        head = values.get("head", "")
        if not head and error is None:
            error = f"{where}: no head (the 'head' column is empty)"
        options = {k: v for k, v in values.items() if k in OPTION_NAMES and v != ""}
        yield _job(_resolve(head, base), where, options, base, values.get("id") or None, error)


def _json_job(path: Path, number: int, text: str) -> HeadJob:
    try:
        item = json.loads(text)
    except json.JSONDecodeError as err:
        return _job("", f"{path} line {number}", {}, str(path.parent), f"row{number}",
                    f"{path} line {number}: not JSON ({err.msg})")
    return _object_job(path, number, item)


def _object_job(path: Path, number: int, item: Any) -> HeadJob:
    where = f"{path} line {number}"
    base = str(path.parent)
    if isinstance(item, str):
        item = {"head": item}
    if not isinstance(item, dict):
        return _job("", where, {}, base, f"row{number}", f"{where}: expected an object with a 'head', got "
                                                           f"{type(item).__name__}")
    unknown = [k for k in item if k not in COLUMNS]
    head = item.get("head")
    error = None
    if unknown:
        error = f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} " \
                f"(keys: {', '.join(COLUMNS)})"
    elif not isinstance(head, str) or not head:
        error = f"{where}: no head (give 'head': a mesh file)"
    ident = item.get("id")
    options = {k: v for k, v in item.items() if k in OPTION_NAMES and v is not None}
    head_text = head if isinstance(head, str) else ""
    return _job(_resolve(head_text, base) if head_text else "", where, options, base,
                str(ident) if ident is not None else (None if head_text else f"row{number}"), error)


def _resolve(head: str, base: str) -> str:
    if not head:
        return ""
    return head if os.path.isabs(head) else os.path.join(base, head)


def _json_array_items(path: Path, f: TextIO, chunk: int = 1 << 16) -> Iterator[Tuple[int, Any]]:
    """(line number, item) of a JSON array (or ``{"heads": [...]}``) read chunk by chunk: each
    item is decoded as soon as it is complete, so the file is never held whole."""
    decoder = json.JSONDecoder()
    buffer = ""
    line = 1
    eof = False

    def fill() -> bool:
        nonlocal buffer, eof
        if eof:
            return False
        more = f.read(chunk)
        if not more:
            eof = True
            return False
        buffer += more
        return True

    def skip(chars: str) -> None:
        nonlocal buffer, line
        while True:
            stripped = buffer.lstrip(chars)
            line += buffer[:len(buffer) - len(stripped)].count("\n")
            buffer = stripped
            if buffer or not fill():
                return

    skip(" \t\r\n")
    if buffer.startswith("{"):  # {"heads": [ ... ]}: find the list after the key
        while '"heads"' not in buffer and fill():
            pass
        at = buffer.find('"heads"')
        colon = buffer.find(":", at) if at >= 0 else -1
        while colon < 0 and at >= 0 and fill():
            colon = buffer.find(":", at)
        if at < 0 or colon < 0:
            raise ValueError(f"{path} line {line}: a JSON manifest is a list of heads or {{\"heads\": [...]}}")
        line += buffer[:colon + 1].count("\n")
        buffer = buffer[colon + 1:]
        skip(" \t\r\n")
    if not buffer.startswith("["):
        raise ValueError(f"{path} line {line}: a JSON manifest is a list of heads or {{\"heads\": [...]}}")
    buffer = buffer[1:]
    while True:
        skip(" \t\r\n,")
        if not buffer:
            raise ValueError(f"{path} line {line}: the list of heads is not closed (']' missing)")
        if buffer.startswith("]"):
            return
        while True:
            try:
                item, end = decoder.raw_decode(buffer)
                # a number or word cut at a chunk's end decodes early: wait for what follows it
                if end == len(buffer) and not eof and not buffer[end - 1] in "}]\"":
                    raise json.JSONDecodeError("cut", buffer, end)
                break
            except json.JSONDecodeError as err:
                if not fill():
                    raise ValueError(f"{path} line {line + buffer[:err.pos].count(chr(10))}: not JSON "
                                     f"({err.msg})") from None
        yield line, item
        line += buffer[:end].count("\n")
        buffer = buffer[end:]


def parse_options(job: HeadJob) -> Dict[str, Any]:
    """A job's manifest options as :func:`blendcore.transfer_rig` arguments (``units``,
    ``landmarks``, ``reference_landmarks``, ``correspondence``, ``parts``, ``force``).
    ValueError (or FileNotFoundError) naming where the job was listed and the option."""
    out: Dict[str, Any] = {}
    options = job.options
    where = job.where
    try:
        if "units" in options:
            value = options["units"]
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                value = repr(float(value))
            from ..units import parse_units

            out["units"] = parse_units(str(value))
        if "landmarks" in options:
            out["landmarks"], reference = _landmarks(options["landmarks"], Path(job.base))
            if reference is not None:
                out["reference_landmarks"] = reference
        if "correspondence" in options:
            corr = Path(str(options["correspondence"]))
            corr = corr if corr.is_absolute() else Path(job.base) / corr
            if corr.suffix.lower() != ".npz":
                raise ValueError(f"{corr}: a correspondence is saved as .npz")
            if not corr.is_file():
                raise FileNotFoundError(f"{corr}: no such file")
            out["correspondence"] = str(corr)
        if "parts" in options:
            out["parts"] = _parts(options["parts"])
        if "force" in options:
            out["force"] = _flag(options["force"])
    except (ValueError, FileNotFoundError) as err:
        text = " ".join(str(err).split())
        raise type(err)(f"{where}: {text}") from None
    return out


def _flag(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off", ""):
        return False
    raise ValueError(f"force: expected true or false, got {value!r}")


def _parts(value: Any) -> Dict[str, str]:
    from ..character import check_kind

    if isinstance(value, dict):
        items = [(str(k), str(v)) for k, v in value.items()]
    else:
        items = []
        for item in str(value).split(","):
            if not item.strip():
                continue
            if "=" not in item:
                raise ValueError(f"parts: {item!r} is not NAME=KIND")
            name, kind = (x.strip() for x in item.split("=", 1))
            items.append((name, kind))
    return {name: check_kind(kind, f"parts {name}") for name, kind in items}


def _landmarks(value: Any, base: Path):
    """(source landmarks, reference landmarks or None): an object of name → index, inline
    ``name=index,…``, a file, or ``SRC_FILE:REF_FILE`` (as ``blendcore transfer --landmarks``)."""
    from ..named_landmarks import check_landmarks, parse_landmarks

    if isinstance(value, dict):
        return check_landmarks({str(k): v for k, v in value.items()}, 1 << 62, "landmarks"), None
    text = str(value).strip()

    def file(name: str) -> Path:
        p = Path(name)
        return p if p.is_absolute() else base / p

    if "=" in text and not file(text).is_file():
        return parse_landmarks(text, where="landmarks"), None
    if ":" in text and not file(text).is_file():
        first, second = text.split(":", 1)
        return _landmark_file(file(first)), _landmark_file(file(second))
    source = _landmark_file(file(text))
    return source, (None if isinstance(source, dict) else source)


def _landmark_file(path: Path):
    from ..named_landmarks import looks_named, parse_landmarks
    import numpy as np

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such landmark file")
    text = path.read_text()
    if looks_named(text):
        return parse_landmarks(text, where=str(path))
    try:
        return np.array([int(t) for t in text.replace(",", " ").split() if not t.startswith("#")], dtype=np.int64)
    except ValueError:
        raise ValueError(f"{path}: landmark files hold whitespace- or comma-separated vertex indices, or "
                         "'name index' lines of named landmarks") from None
