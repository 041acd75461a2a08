"""The batch's report: one row per head (the fit's figures and gates, the times, the outputs and
their SHA-256, the error of a head that failed), kept three ways in the output folder:

* ``batch_report.jsonl``: a journal, one JSON row appended (and flushed) as each head ends, so
  an interrupted batch loses nothing it finished; a torn last line is ignored when read back.
* ``batch_report.csv`` and ``batch_report.json`` (the rows and a summary): rewritten
  atomically every few seconds and at the end, so either file is always a complete, valid
  report of the heads finished so far.

Resume (:func:`previous_rows`, :func:`is_complete`): a head whose last row says done under the
same settings, and whose outputs still have the recorded checksums, is skipped.
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional

from .._atomic import atomic_path
from .checksums import sha256
from .settings import REPORT_NAME
from .worker import FIT_FIELDS, TIME_FIELDS

#: the CSV's columns, in order (the JSON rows have these and ``warnings``)
CSV_FIELDS = (["index", "id", "status", "error", "head", "where", "output", "output_sha256", "correspondence",
               "correspondence_sha256", "preview", "preview_sha256", "correspondence_origin", "source_vertices",
               "source_meters_per_unit", "source_unit_origin", "shape_count"]
              + [f"fit_{k}" for k in FIT_FIELDS] + [f"seconds_{k}" for k in TIME_FIELDS]
              + ["worker", "worker_preparations", "attempts", "settings"])
#: statuses: done (this run), skipped (complete from an earlier run), checked (dry run), failed
SUCCESS = ("done", "skipped", "checked")


def report_paths(output_dir: Path) -> Dict[str, Path]:
    output_dir = Path(output_dir)
    return {kind: output_dir / f"{REPORT_NAME}.{kind}" for kind in ("jsonl", "csv", "json")}


def previous_rows(output_dir: Path) -> Dict[str, Dict[str, Any]]:
    """``{head id: its last row}`` from the journal of earlier runs in ``output_dir`` (empty
    when there is none); lines that do not parse (a torn last line) are left out."""
    path = report_paths(output_dir)["jsonl"]
    rows: Dict[str, Dict[str, Any]] = {}
    if not path.is_file():
        return rows
    with open(path, encoding="utf-8") as f:
        for line in f:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and isinstance(row.get("id"), str):
                rows[row["id"]] = row
    return rows


def is_complete(row: Optional[Dict[str, Any]], settings_digest: str) -> bool:
    """Whether a previous row's head needs no redoing: done (or skipped) under these settings,
    every output it recorded still there with the same SHA-256."""
    if not row or row.get("status") not in ("done", "skipped") or row.get("settings") != settings_digest:
        return False
    for key in ("output", "correspondence", "preview"):
        path, digest = row.get(key), row.get(f"{key}_sha256")
        if key == "output" and not (path and digest):
            return False
        if path and (digest is None or sha256(path) != digest):
            return False
    return True


def _sync(f) -> None:
    f.flush()
    os.fsync(f.fileno())


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


class ReportWriter:
    """Rows of a running batch, written as they come (see the module's docstring)."""

    def __init__(self, output_dir: Path, summary: Dict[str, Any], every_seconds: float = 5.0,
                 earlier: Optional[Dict[str, Dict[str, Any]]] = None) -> None:
        self.paths = report_paths(output_dir)
        self.rows: List[Dict[str, Any]] = []
        self.summary = dict(summary)
        self._every = every_seconds
        self._last = time.monotonic()
        self._earlier = earlier or {}
        self._journal = open(self.paths["jsonl"], "a", encoding="utf-8")

    def add(self, row: Dict[str, Any]) -> None:
        self.rows.append(row)
        self._journal.write(json.dumps(row, sort_keys=True, default=str) + "\n")
        self._journal.flush()
        if time.monotonic() - self._last >= self._every:
            self.write()

    def write(self, summary: Optional[Dict[str, Any]] = None) -> None:
        """Rewrite the CSV and the JSON (atomically) with the rows so far, sorted by index; each
        streamed to its file row by row (never one string of the whole report)."""
        started = time.monotonic()
        if summary is not None:
            self.summary.update(summary)
        rows = sorted(self.rows, key=lambda r: r.get("index", 0))
        with atomic_path(self.paths["csv"]) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(CSV_FIELDS)
            for row in rows:
                writer.writerow([_cell(row.get(k)) for k in CSV_FIELDS])
            _sync(f)
        with atomic_path(self.paths["json"]) as tmp, open(tmp, "w", encoding="utf-8") as f:
            f.write('{"summary": ' + json.dumps(self.summary, default=str) + ',\n "rows": [')
            for i, row in enumerate(rows):
                f.write(("\n  " if i == 0 else ",\n  ") + json.dumps(row, default=str))
            f.write("\n ]}\n")
            _sync(f)
        self._last = time.monotonic()
        # a report of many rows is rewritten less often: at most a tenth of the time goes to it
        self._every = max(self._every, 10.0 * (self._last - started))

    def close(self, summary: Dict[str, Any]) -> None:
        """The final CSV and JSON; the journal compacted to one row per head (this run's, and the
        earlier runs' of heads this run did not list)."""
        self._journal.close()
        self.write(summary)
        mine = {r["id"] for r in self.rows}
        keep = [r for i, r in self._earlier.items() if i not in mine] + sorted(self.rows, key=lambda r: r["index"])
        with atomic_path(self.paths["jsonl"]) as tmp, open(tmp, "w", encoding="utf-8") as f:
            for row in keep:
                f.write(json.dumps(row, sort_keys=True, default=str) + "\n")
            _sync(f)


@dataclass
class BatchReport:
    """What :func:`blendcore.batch` did.

    Attributes:
        rows: one dict per head, in the order the heads were listed (see :data:`CSV_FIELDS`).
        summary: the counts, the engine, the times, heads per minute, the driver's peak memory.
        paths: ``{"csv", "json", "jsonl"}``: the report's files.
    """

    rows: List[Dict[str, Any]] = field(default_factory=list)
    summary: Dict[str, Any] = field(default_factory=dict)
    paths: Dict[str, Path] = field(default_factory=dict)

    def count(self, status: str) -> int:
        return sum(1 for r in self.rows if r["status"] == status)

    @property
    def failed(self) -> List[Dict[str, Any]]:
        return [r for r in self.rows if r["status"] not in SUCCESS]

    @property
    def exit_code(self) -> int:
        """0: every head done (this run or an earlier one); 3: some failed; 1: nothing done."""
        good = sum(1 for r in self.rows if r["status"] in SUCCESS)
        if good == 0:
            return 1
        return 0 if good == len(self.rows) else 3

    def text(self) -> str:
        """The summary printed at the end of a batch."""
        s = self.summary
        lines = [f"batch: {len(self.rows)} head{'s' if len(self.rows) != 1 else ''}: {self.count('done')} done, "
                 f"{self.count('skipped')} skipped (complete from an earlier run), "
                 + (f"{self.count('checked')} checked (dry run), " if self.count("checked") else "")
                 + f"{len(self.failed)} failed, in {s.get('seconds', 0):.1f} s on {s.get('engine', '?')}"]
        if s.get("heads_per_minute"):
            lines.append(f"  {s['heads_per_minute']:.1f} heads per minute; per head (mean of those done): "
                         + ", ".join(f"{k} {v:.3f} s" for k, v in (s.get("mean_seconds") or {}).items()))
        for row in self.failed[:10]:
            lines.append(f"  failed: {row['id']}: {row['error']}")
        if len(self.failed) > 10:
            lines.append(f"  … and {len(self.failed) - 10} more (see the report)")
        lines.append(f"  report: {self.paths.get('csv')} and {self.paths.get('json')}")
        return "\n".join(lines)


def mean_seconds(rows: Iterable[Dict[str, Any]]) -> Dict[str, float]:
    """The mean per-stage seconds of the heads done this run (read, fit, transfer with its
    set-up, write with the correspondence and preview, total)."""
    done = [r for r in rows if r["status"] == "done"]
    if not done:
        return {}

    def mean(*keys: str) -> float:
        return sum(sum(float(r.get(f"seconds_{k}") or 0.0) for k in keys) for r in done) / len(done)

    return {"read": mean("read"), "fit": mean("fit"), "transfer": mean("setup", "transfer", "parts"),
            "write": mean("write", "save"), "total": mean("total")}
