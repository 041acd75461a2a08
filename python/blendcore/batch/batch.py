"""``bc.batch``: a rig for every head of a list, through one engine (see
:mod:`blendcore.batch.engines`), with a report that a rerun resumes from."""

from __future__ import annotations

import contextlib
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, Optional, Sequence, Union

from .engines import make_engine
from .manifest import HeadJob, count_heads, iter_heads
from .report import BatchReport, ReportWriter, is_complete, mean_seconds, previous_rows, report_paths
from .._atomic import remove_temporaries
from .settings import FORMATS, BatchSettings, output_paths
from .worker import failed_row

PathLike = Union[str, Path]


def batch(reference: PathLike, heads: Union[PathLike, Sequence[PathLike]], output_dir: PathLike, *,
          format: str = "glb", method: Optional[str] = None, shapes: Optional[Sequence[str]] = None,
          units: Optional[float] = None, force: bool = False, neutral: Optional[str] = None,
          sparse: Union[bool, str] = "auto", preview: bool = False, save_correspondence: bool = True,
          scheduler: Any = None, workers: Optional[int] = None, max_in_flight: Optional[int] = None,
          retries: int = 2, resume: bool = True, dry_run: bool = False, progress: bool = False,
          log: Optional[Callable[[str], None]] = None) -> BatchReport:
    """Transfer ``reference``'s shapes onto every head of ``heads`` and write each rig to
    ``output_dir``.

    Per head, through :func:`blendcore.transfer_rig` (what ``blendcore transfer`` runs): fit the
    correspondence, or reuse the one the manifest names; transfer; write
    ``OUTDIR/<id>.<format>`` (atomically, the same bytes ``blendcore transfer`` writes) and the
    fitted correspondence ``OUTDIR/<id>.correspondence.npz``; with ``preview`` a PNG thumbnail
    ``OUTDIR/<id>.preview.png``. The report (``OUTDIR/batch_report.csv``, ``.json``, and the
    journal ``.jsonl``) gets a row per head.

    Args:
        reference: the reference rig (a path, or a shipped name: ``"ict"``).
        heads: a folder, a glob, a manifest (``.csv``/``.json``/``.jsonl``, per-head options:
            :mod:`blendcore.batch.manifest`) or a mesh file, or a list of them.
        output_dir: created if missing.
        format: ``glb`` (default), ``gltf``, ``usda``, ``usdc``, ``usd`` (with blendcore[usd]),
            ``obj`` (an OBJ folder per head).
        method, shapes, units, force, neutral, sparse: as :func:`blendcore.transfer_rig` (units:
            for heads whose file and manifest row do not say).
        preview: also a PNG thumbnail per head (matplotlib).
        save_correspondence: save each fitted correspondence.
        scheduler: None (the local process pool), ``"local:N"`` (a Dask LocalCluster),
            ``"tcp://HOST:PORT"`` or a ``distributed.Client``.
        workers: local process-pool workers (default: the cores; 0: in this process).
        max_in_flight: heads submitted at once (default twice the workers).
        retries: how many more times a head whose worker died is tried.
        resume: skip heads whose outputs an earlier run in ``output_dir`` completed (their
            checksums still match) under the same settings.
        dry_run: check every head (its file, its options), transfer none.
        progress: a tqdm bar on stderr (heads per minute, ETA).
        log: where lines are said (the Dask dashboard's address); None: nowhere.

    Returns:
        a :class:`~blendcore.batch.report.BatchReport` (``exit_code``: 0 every head done, 3 some
        failed, 1 none done).

    Raises:
        ValueError for a bad option or a malformed manifest header (naming file and line),
        FileNotFoundError for a missing reference, ImportError for a missing extra (usd, dask,
        preview). A head that fails never raises: it is a row of the report.
    """
    from .. import methods as registry

    say = log or (lambda line: None)
    started = time.perf_counter()
    if format not in FORMATS:
        raise ValueError(f"format: unknown {format!r} (known: {', '.join(FORMATS)})")
    method = method or registry.DEFAULT_METHOD
    if method not in registry.available_methods():
        raise ValueError(f"method: unknown {method!r} (available: {', '.join(registry.available_methods())})")
    if format in ("usd", "usda", "usdc"):
        from ..formats.usd import _pxr
        _pxr()  # the extra's error before any work
    if preview:
        from ..preview import _pyplot
        _pyplot()
    reference_text = _reference(reference)
    if isinstance(heads, (str, Path)):
        heads = [heads]
    heads = [str(h) for h in heads]
    output = Path(output_dir).resolve()
    output.mkdir(parents=True, exist_ok=True)
    settings = BatchSettings(reference=reference_text, output_dir=str(output), format=format, method=method,
                             shapes=tuple(shapes) if shapes is not None else None, units=units, force=bool(force),
                             neutral=neutral, sparse=sparse, preview=bool(preview),
                             save_correspondence=bool(save_correspondence), dry_run=bool(dry_run))
    total = count_heads(heads)  # a streamed pass (the header's errors come here, before any work)
    earlier = previous_rows(output) if resume else {}
    digest = settings.digest()
    engine = make_engine(scheduler, workers, max_in_flight, retries, log=say)
    summary: Dict[str, Any] = {"reference": reference_text, "heads": total, "output_dir": str(output),
                               "format": format, "method": method, "engine": engine.description,
                               "workers": engine.workers, "settings": digest, "dry_run": bool(dry_run)}
    writer = ReportWriter(output, summary, earlier=earlier)
    bar = _progress_bar(total) if progress else None
    direct: list = []  # rows the driver makes itself (bad manifest rows, resumed heads)

    def dispatched() -> Iterator[HeadJob]:
        for job in iter_heads(heads):
            if job.error:
                direct.append(failed_row(job, settings, job.error))
            elif not dry_run and is_complete(earlier.get(job.id), digest) and \
                    earlier[job.id].get("head") == job.head:
                row = dict(earlier[job.id])
                row.update(status="skipped", index=job.index, where=job.where)
                direct.append(row)
            else:
                yield job
            _flush_direct(direct, writer, bar)

    interrupted = False
    try:
        for row in engine.run(dispatched(), settings):
            _add(writer, bar, row)
        _flush_direct(direct, writer, bar)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        engine.close()
        if bar is not None:
            bar.close()
        rows = sorted(writer.rows, key=lambda r: r["index"])
        leftovers = 0
        if not interrupted:
            # every worker is done: what a killed one was writing is left half-written beside
            # its target (its head was run again); remove it (a folder gone meanwhile, or a file
            # that cannot be removed, must not hide the batch's own result or error)
            with contextlib.suppress(OSError):
                leftovers = remove_temporaries(output, _output_names(settings, rows))
        elapsed = time.perf_counter() - started
        done = sum(1 for r in rows if r["status"] == "done")
        summary.update(seconds=elapsed, done=done, skipped=sum(1 for r in rows if r["status"] == "skipped"),
                       checked=sum(1 for r in rows if r["status"] == "checked"),
                       failed=sum(1 for r in rows if r["status"] == "failed"),
                       heads_per_minute=60.0 * done / elapsed if done and elapsed > 0 else 0.0,
                       mean_seconds=mean_seconds(rows), restarts=getattr(engine, "restarts", 0),
                       driver_peak_rss_mb=_peak_rss_mb(), interrupted=interrupted,
                       removed_temporaries=leftovers)
        writer.close(summary)
    return BatchReport(rows=rows, summary=summary, paths=report_paths(output))


def _output_names(settings: BatchSettings, rows: Sequence[Dict[str, Any]]) -> set:
    """The names of the files this batch writes for its heads (rigs, correspondences, previews)."""
    names = set()
    for row in rows:
        for path in output_paths(settings, str(row["id"])).values():
            if path is not None:
                names.add(path.name)
    return names


def _flush_direct(direct: list, writer: ReportWriter, bar) -> None:
    while direct:
        _add(writer, bar, direct.pop(0))


def _add(writer: ReportWriter, bar, row: Dict[str, Any]) -> None:
    writer.add(row)
    if bar is not None:
        bar.update(1)
        elapsed = bar.format_dict.get("elapsed") or 0.0
        if elapsed > 0:
            bar.set_postfix_str(f"{60.0 * bar.n / elapsed:.1f} heads/min", refresh=False)


def _progress_bar(total: int):
    from tqdm import tqdm

    return tqdm(total=total, unit="head", desc="batch", file=sys.stderr, dynamic_ncols=True)


def _reference(reference: PathLike) -> str:
    from ..reference_rigs import REFERENCE_RIGS

    path = Path(reference)
    if path.exists():
        return str(path.resolve())
    if str(reference) in REFERENCE_RIGS:
        return str(reference)
    raise FileNotFoundError(f"{reference}: no such file or folder (or give a shipped reference rig by name: "
                            f"{', '.join(REFERENCE_RIGS)})")


def _peak_rss_mb() -> float:
    """This process's peak resident memory, MB: Linux's VmHWM (of this program only; getrusage's
    ru_maxrss also keeps the high-water mark of the process it was forked from before exec),
    else getrusage (macOS reports bytes, others KiB)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1 << 20) if sys.platform == "darwin" else peak / 1024.0
