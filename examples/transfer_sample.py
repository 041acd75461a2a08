"""Transfer every blendshape of a reference rig (a folder of OBJ files with one topology,
including neutral.obj) onto a source face mesh, and write one OBJ per blendshape.

    python examples/transfer_sample.py data/sample/reference data/sample/source_face.obj -o out/demo

Uses the relative mode by default (the change from the reference neutral to each
blendshape is carried over); --absolute uses the paper's plain Eq. 4 target instead.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import blendcore as bc


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("reference_folder", type=Path)
    parser.add_argument("source_mesh", type=Path)
    parser.add_argument("-o", "--output", type=Path, required=True)
    parser.add_argument("--lam", type=float, default=1.0)
    parser.add_argument("--weighting", choices=["uniform", "area"], default="uniform")
    parser.add_argument("--absolute", action="store_true", help="no reference neutral (Eq. 4 as in the paper)")
    args = parser.parse_args(argv)

    neutral_path = args.reference_folder / "neutral.obj"
    shape_paths = sorted(p for p in args.reference_folder.glob("*.obj") if p.name != "neutral.obj")
    if not shape_paths:
        print(f"error: no blendshape OBJ files in {args.reference_folder}", file=sys.stderr)
        return 1
    V, F = bc.read_mesh(args.source_mesh)
    neutral, _ = bc.read_mesh(neutral_path)
    shapes = np.stack([bc.read_mesh(p)[0] for p in shape_paths])
    print(f"source {args.source_mesh}: {len(V)} vertices, {len(F)} triangles")
    print(f"reference rig {args.reference_folder}: {len(shapes)} blendshapes of {shapes.shape[1]} vertices")

    start = time.perf_counter()
    solver = bc.StructureAwareTransfer(V, F, lam=args.lam, weighting=args.weighting)
    setup = time.perf_counter() - start
    start = time.perf_counter()
    outputs = solver.transfer_many(shapes, reference_neutral=None if args.absolute else neutral)
    elapsed = time.perf_counter() - start

    args.output.mkdir(parents=True, exist_ok=True)
    mode = "absolute" if args.absolute else "relative"
    print(f"set-up {setup * 1e3:.1f} ms; {len(shapes)} transfers ({mode}, lam={args.lam}, "
          f"{args.weighting} weighting) in {elapsed * 1e3:.1f} ms")
    for path, shape, out in zip(shape_paths, shapes, outputs):
        target = args.output / path.name
        bc.write_mesh(target, out, F)
        e = bc.transfer_error(out, shape, V, F, lam=args.lam, weighting=args.weighting)
        moved = np.linalg.norm(out - V, axis=1).max()
        print(f"  wrote {target}  (max displacement {moved:.3f}, error e={e.total:.4f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
