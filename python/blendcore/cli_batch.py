"""``blendcore batch``: a rig for every head of a folder, a glob or a manifest (``bc.batch``).

Exit codes: 0 every head done (now or in an earlier run of the same output folder), 3 some
heads failed (each is a row of the report with its reason), 1 nothing was done (or bad input
before any head: a missing reference, a malformed manifest header), 2 bad usage.

Registered by :func:`blendcore.cli.build_parser`; a thin caller of :func:`blendcore.batch`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_SOME_FAILED = 3


def _cmd_batch(args: argparse.Namespace) -> int:
    from .batch import batch

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if args.workers is not None and args.workers < 0:
        raise ValueError("--workers: at least 0 (0: in this process)")
    report = batch(args.reference_rig, [str(h) for h in args.heads], args.output, format=args.format,
                   method=args.method, shapes=args.shapes, units=args.units, force=args.force,
                   neutral=args.neutral, sparse={"auto": "auto", "on": True, "off": False}[args.sparse],
                   preview=args.preview, save_correspondence=not args.no_correspondence,
                   scheduler=args.scheduler, workers=args.workers, max_in_flight=args.max_in_flight,
                   retries=args.retries, resume=not args.no_resume, dry_run=args.dry_run,
                   progress=not args.no_progress and sys.stderr.isatty(), log=log)
    print(report.text())
    return report.exit_code


def add_parser(sub, formats: str) -> None:
    """The ``batch`` sub-command's parser, on ``sub`` (argparse's sub-parsers)."""
    from .cli import _shape_list, _units
    from .methods import DEFAULT_METHOD, available_methods
    from .batch.settings import FORMATS

    methods = list(available_methods())
    p = sub.add_parser(
        "batch", help="a rig for every head of a folder, glob or manifest (a process pool or Dask)",
        description="Transfer REFERENCE_RIG's shapes onto every head and write each rig to OUTDIR/<id>.<format>, "
                    "with the fitted correspondence (<id>.correspondence.npz) and a report (batch_report.csv, "
                    ".json). HEADS: folders, globs (quoted), mesh files, or manifests (.csv/.json/.jsonl: a 'head' "
                    "column and per-head id, units, landmarks, correspondence, parts, force). A rerun skips the "
                    "heads whose outputs are complete.",
        epilog="exit codes: 0 every head done, 3 some failed (see the report), 1 nothing done, 2 bad usage")
    p.add_argument("reference_rig", type=Path, metavar="REFERENCE_RIG",
                   help="the reference rig, or `ict` (the one shipped with blendcore)")
    p.add_argument("heads", nargs="+", metavar="HEADS", help="a folder, a glob, a manifest or a mesh file (several)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR", help="the output folder")
    p.add_argument("--format", choices=list(FORMATS), default="glb",
                   help=f"the rigs' format (default glb; obj: an OBJ folder per head; usd*: blendcore[usd]). "
                        f"Rig formats: {formats}")
    default = DEFAULT_METHOD if DEFAULT_METHOD in methods else "structure-aware"
    p.add_argument("--method", choices=methods, default=default, help=f"transfer method (default {default})")
    p.add_argument("--shapes", type=_shape_list, metavar="a,b,c", help="only these blendshapes, in this order")
    p.add_argument("--units", type=_units, default=None, metavar="UNIT",
                   help="the heads' unit when neither their file nor the manifest says (as `transfer --units`)")
    p.add_argument("--force", action="store_true", help="accept correspondence fits that measure poor")
    p.add_argument("--neutral", metavar="NAME", help="OBJ-folder reference: the neutral's file (default neutral.obj)")
    p.add_argument("--sparse", choices=["auto", "on", "off"], default="auto",
                   help="glTF output: sparse morph-target accessors (default auto)")
    p.add_argument("--preview", action="store_true", help="also a PNG thumbnail per head (<id>.preview.png)")
    p.add_argument("--no-correspondence", action="store_true", help="do not save the fitted correspondences")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local process-pool workers (default: the machine's cores; 0: in this process)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT|local:N",
                   help="run on Dask distributed (blendcore[dask]): a scheduler's address, or local:N for a "
                        "LocalCluster of N worker processes; the dashboard's address is printed")
    p.add_argument("--max-in-flight", type=int, default=None, metavar="N",
                   help="heads submitted at once (default twice the workers): bounds memory")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help="how many more times a head whose worker died is tried (default 2)")
    p.add_argument("--no-resume", action="store_true",
                   help="do every head again, even those an earlier run completed")
    p.add_argument("--dry-run", action="store_true",
                   help="check every head (its file, its manifest options) and write the report; transfer none")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (off anyway when stderr is not a "
                                                              "terminal)")
    p.set_defaults(run=_cmd_batch)
