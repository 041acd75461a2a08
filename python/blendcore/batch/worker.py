"""One head of a batch, in a worker process: :func:`run_head` fits (or loads) the correspondence,
transfers the rig through :func:`blendcore.transfer_rig` (the pipeline the command line and the
Blender add-on run), writes it with :func:`blendcore.formats.rig_io.write_rig` (atomically), saves
the correspondence and optionally a preview, and returns a small result row. It never raises: a
head that fails is a row with its reason.

The reference is prepared once per worker process (:func:`prepared_reference`): read, and its
contact shapes searched, on the first head; every later head of the same reference (same path,
same files' times and sizes) reuses it. :data:`PREPARATIONS` counts the preparations in this
process, and every row says how many there had been (``worker_preparations``), so a test or a
user can check it.

Test-only hook: with ``BLENDCORE_BATCH_TEST_KILL=ID:MARKER`` in a worker's environment, the head
``ID``, when the file ``MARKER`` does not exist yet, creates it and kills its own process with
SIGKILL after the rig is written and before the correspondence is saved and its row returned:
a worker that dies in the middle of a head (tests/python/test_batch_engines.py); with an empty
MARKER (``ID:``) it does so every time. Nothing else reads it.
"""

from __future__ import annotations

import os
import signal
import socket
import time
from pathlib import Path
from typing import Any, Dict, Optional

from .checksums import sha256
from .manifest import HeadJob, parse_options
from .settings import BatchSettings, output_paths

#: how many times this process prepared a reference (read it, found its contact shapes)
PREPARATIONS = 0
_PREPARED: Dict[tuple, Any] = {}
TEST_KILL_VARIABLE = "BLENDCORE_BATCH_TEST_KILL"

#: the fit's figures a row carries (from the correspondence's report), in the CSV's order
FIT_FIELDS = ("accepted", "residual_median", "residual_p95", "covered_fraction", "flipped_triangles",
              "alignment_score", "matched_fraction", "deformation", "scale", "iterations", "quality")
#: the per-stage seconds a row carries
TIME_FIELDS = ("prepare", "read", "fit", "setup", "transfer", "parts", "write", "save", "total")


def _signature(reference: str) -> tuple:
    path = Path(reference)
    if not path.exists():
        return ("shipped",)
    if path.is_dir():
        return tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in sorted(path.iterdir()) if p.is_file())
    stat = path.stat()
    return ((path.name, stat.st_mtime_ns, stat.st_size),)


def prepared_reference(reference: str, neutral: Optional[str] = None):
    """The :class:`blendcore.rig_transfer.PreparedReference` of ``reference`` in this process:
    made on the first call, reused while the reference's files are unchanged."""
    global PREPARATIONS
    from ..rig_transfer import PreparedReference

    key = (reference, neutral, _signature(reference))
    found = _PREPARED.get(key)
    if found is None:
        _PREPARED.clear()  # one reference per batch: keep one
        found = PreparedReference(reference, neutral)
        PREPARATIONS += 1
        _PREPARED[key] = found
    return found


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def base_row(job: HeadJob, settings: BatchSettings, attempt: int = 1) -> Dict[str, Any]:
    """The row of a head before anything is done: ids, paths, status ``failed`` with no error."""
    paths = output_paths(settings, job.id)
    return {"index": job.index, "id": job.id, "head": job.head, "where": job.where, "status": "failed",
            "error": "", "output": str(paths["rig"]), "output_sha256": None, "correspondence": None,
            "correspondence_sha256": None, "preview": None, "preview_sha256": None, "correspondence_origin": None,
            "source_vertices": None, "source_meters_per_unit": None, "source_unit_origin": None,
            "shape_count": None, "warnings": [], **{f"fit_{k}": None for k in FIT_FIELDS},
            **{f"seconds_{k}": 0.0 for k in TIME_FIELDS}, "worker": None, "worker_preparations": None,
            "attempts": attempt, "settings": settings.digest()}


def failed_row(job: HeadJob, settings: BatchSettings, error: str, attempt: int = 1) -> Dict[str, Any]:
    """The row of a head that failed before or outside its worker (a bad manifest row, a worker
    that died too often)."""
    row = base_row(job, settings, attempt)
    row["error"] = error
    return row


def _message(err: BaseException, job: HeadJob) -> str:
    if isinstance(err, KeyError) and err.args:
        text = str(err.args[0])
    else:
        text = str(err) or type(err).__name__
    text = " ".join(text.split())
    if job.head and job.head not in text and job.where not in text:
        text = f"{job.head}: {text}"
    return text


def run_head(job: HeadJob, settings: BatchSettings, attempt: int = 1) -> Dict[str, Any]:
    """Do one head (see the module's docstring); returns its row, never raises."""
    start = time.perf_counter()
    row = base_row(job, settings, attempt)
    row["worker"] = worker_name()
    try:
        if job.error:
            raise ValueError(job.error)
        options = parse_options(job)
        if not job.head or not Path(job.head).exists():
            raise FileNotFoundError(f"{job.head or '(no head)'}: no such file")
        if settings.dry_run:
            row["status"] = "checked"
            return row
        _transfer(job, settings, options, row)
        row["status"] = "done"
    except Exception as err:  # noqa: BLE001 (a head's failure is its row, never the batch's)
        row["status"] = "failed"
        row["error"] = _message(err, job)
    finally:
        row["seconds_total"] = time.perf_counter() - start
        row["worker_preparations"] = PREPARATIONS
    return row


def _transfer(job: HeadJob, settings: BatchSettings, options: Dict[str, Any], row: Dict[str, Any]) -> None:
    from .. import correspondence_steps as steps
    from ..formats.rig_io import write_rig
    from ..rig_transfer import transfer_rig

    before, count = time.perf_counter(), PREPARATIONS
    reference = prepared_reference(settings.reference, settings.neutral)
    if PREPARATIONS != count:  # this head prepared it (the contact shapes: in its transfer below)
        row["seconds_prepare"] = time.perf_counter() - before
    units = options.pop("units", settings.units)
    force = options.pop("force", settings.force)
    # the arguments `blendcore transfer` passes (cli._cmd_transfer), so the files are the same
    rig, report = transfer_rig(reference, job.head, method=settings.method,
                               shapes=list(settings.shapes) if settings.shapes is not None else None,
                               units=units, force=force, neutral=settings.neutral, **options)
    summary = report.as_dict()
    fit = summary["fit"]
    for key in FIT_FIELDS:
        row[f"fit_{key}"] = fit.get(key)
    for key, value in summary["seconds"].items():
        row[f"seconds_{key}"] = value
    row.update(correspondence_origin=report.correspondence_origin, source_vertices=report.source_vertices,
               source_meters_per_unit=summary["source_meters_per_unit"],
               source_unit_origin=summary["source_unit_origin"], shape_count=len(report.shapes),
               warnings=list(report.warnings))
    paths = output_paths(settings, job.id)
    before = time.perf_counter()
    write_rig(paths["rig"], rig, settings.sparse)
    row["seconds_write"] = time.perf_counter() - before
    row["output_sha256"] = sha256(paths["rig"])
    _test_kill(job)
    before = time.perf_counter()
    if paths["correspondence"] is not None and report.correspondence_origin == "fitted":
        steps.with_reference_unit(report.correspondence, report.reference_unit.meters_per_unit).save(
            paths["correspondence"])
        row["correspondence"] = str(paths["correspondence"])
        row["correspondence_sha256"] = sha256(paths["correspondence"])
    if paths["preview"] is not None:
        from ..preview import render_preview

        render_preview(paths["preview"], rig.skin.mesh, max_shapes=3, dpi=40)
        row["preview"] = str(paths["preview"])
        row["preview_sha256"] = sha256(paths["preview"])
    row["seconds_save"] = time.perf_counter() - before


def _test_kill(job: HeadJob) -> None:
    spec = os.environ.get(TEST_KILL_VARIABLE)
    if not spec or ":" not in spec:
        return
    head_id, marker = spec.split(":", 1)
    if head_id != job.id or (marker and os.path.exists(marker)):
        return
    if marker:
        with open(marker, "w") as f:
            f.write(f"{worker_name()}\n")
    os.kill(os.getpid(), signal.SIGKILL)
