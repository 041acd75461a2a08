"""Whole characters (issue 21): the parts of a character moving with its face, measured as a
rigger would check them, on MakeHuman's head with its helper groups and on a remeshed ICT
identity with its own parts (data/realheads/characters.py), through ``bc.transfer_rig("ict", …)``.

Per character:

* the classification of every part (kind, and how it was found);
* **lower teeth** (and every ``jaw`` part): the RMS residual of their jawOpen motion from a rigid
  motion (mm), and its angle against the reference's lower teeth's (degrees);
* **upper teeth** (``skull``): the most they move on any shape (mm);
* **eyeballs**: the most they move on any shape where the reference's do not move (mm);
* **lashes** (``surface``): how far their roots' distance to the lid they are bound to (its
  triangle) changes on any shape (mm), and on each blink how many lash vertices that were outside the skin end up inside it
  (a lash passing through a lid);
* **mouth**: on mouthClose and on jawOpen + mouthClose, how many tooth or tongue vertices that
  were behind the lips come out in front of them (a ray from the vertex straight forward no
  longer meets the skin);
* **time**: the parts' share of the transfer (all 53 shapes), against the skin's.
* on the ICT identity, whose truth is exact (the linear model: identity + the expression's
  offset), every part's largest error against it on jawOpen and eyeBlink_L.

    python benchmarks/character_parts.py [--images docs/images/characters] [--out benchmarks/results]

Writes benchmarks/results/character_parts.md and the front views of neutral, jawOpen, blink and
jawOpen + mouthClose of each character.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "data" / "realheads"))
sys.path.insert(0, str(REPO / "data" / "ict"))
import characters  # noqa: E402

CHARACTERS = ("mh-head-parts", "ict-character")
BLINKS = ("eyeBlink_L", "eyeBlink_R")
PICTURED = ("jawOpen", "eyeBlink_L", "mouthClose+jawOpen")


def _shape(part, name: str) -> np.ndarray:
    """A shape of a part; ``a+b`` is the combination (neutral + both offsets)."""
    mesh = part.mesh
    if "+" in name:
        return mesh.neutral + sum(mesh[n] - mesh.neutral for n in name.split("+"))
    return mesh[name]


def _signed_distance(points: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Distance to the surface, negative behind it (against its face normal at the closest point)."""
    import blendcore as bc

    face, _, closest, distance = bc.closest_points(V, F, points)
    e1, e2 = V[F[face, 1]] - V[F[face, 0]], V[F[face, 2]] - V[F[face, 0]]
    normal = np.cross(e1, e2)
    side = np.sign(np.einsum("ij,ij->i", points - closest, normal))
    return np.where(side < 0, -distance, distance)


def _in_front(points: np.ndarray, V: np.ndarray, F: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Whether a ray from each point straight forward misses the skin (the point is in front of it)."""
    import trimesh

    mesh = trimesh.Trimesh(V, F, process=False)
    hits = mesh.ray.intersects_any(points + 1e-6 * forward, np.tile(forward, (len(points), 1)))
    return ~hits


def measure(name: str, shapes: Optional[Sequence[str]] = None) -> Dict:
    """Every figure of the module docstring for one character (all 53 shapes unless ``shapes``)."""
    import blendcore as bc

    character = characters.build(name)
    start = time.perf_counter()
    rig, report = bc.transfer_rig("ict", character, shapes=shapes)
    total = time.perf_counter() - start
    # the reference in the unit the transfer used it in (the correspondence's scale is per that unit)
    reference = bc.reference_rig("ict").in_units(report.reference_meters_per_unit)
    mm = report.source_unit.meters_per_unit * 1e3
    names = list(rig.names)
    skin = rig.skin.mesh
    corr = report.correspondence
    rotation = np.asarray(corr.rotation) if corr is not None else np.eye(3)
    forward, up = rotation @ np.array([0.0, 0.0, 1.0]), rotation @ np.array([0.0, 1.0, 0.0])
    # the eyes' centres: the reference's eyeballs' carried onto the character by the fit's similarity
    eyes = {side: (float(corr.scale) * rotation @ reference.part(f"eyeball_{side}").mesh.neutral.mean(axis=0)
                   + np.asarray(corr.translation)) if corr is not None else
            reference.part(f"eyeball_{side}").mesh.neutral.mean(axis=0) for side in ("left", "right")}
    out: Dict = {"name": name, "parts": {}, "seconds": dict(report.seconds), "total_seconds": total,
                 "warnings": list(report.warnings), "vertices": character.vertex_count,
                 "skin_vertices": skin.vertex_count}
    ref_teeth = bc.RigidPartMotion(reference.part("lower_teeth").mesh.neutral,
                                   reference.part("lower_teeth").mesh.select(names).targets)
    ref_eyes_still = {n: max(np.abs(reference.part(p).mesh[n] - reference.part(p).mesh.neutral).max()
                             for p in ("eyeball_left", "eyeball_right")) == 0.0 for n in names}
    truth = _truth(name, character, names) if name == "ict-character" else None
    jaw = names.index("jawOpen") if "jawOpen" in names else None
    for part in rig.parts:
        kind = report.parts[part.name]
        row: Dict = {"kind": kind, "how": report.part_sources.get(part.name, ""), "vertices": part.vertex_count}
        if len(part.mesh.names):
            moved = np.linalg.norm(part.mesh.targets - part.mesh.neutral, axis=2).max(axis=1) * mm
            row["max_motion_mm"] = float(moved.max())
            if kind in ("jaw", "eye_left", "eye_right") and jaw is not None:
                fit = bc.RigidPartMotion(part.mesh.neutral, part.mesh.targets[jaw][None])
                row["jaw_rigid_residual_mm"] = fit.residual(0) * mm
                row["jaw_angle_deg"] = fit.rotation_degrees(0)
                row["reference_jaw_angle_deg"] = ref_teeth.rotation_degrees(jaw)
            if kind in ("eye_left", "eye_right"):
                still = [j for j, n in enumerate(names) if ref_eyes_still[n]]
                row["eye_motion_where_reference_still_mm"] = float(moved[still].max()) if still else 0.0
            if kind == "surface":
                row.update(_surface_figures(part, skin, names, mm, eyes, up))
            if kind in ("jaw", "skull"):
                row.update(_mouth_figures(part, skin, names, forward))
            if truth is not None and part.name in truth:
                errors = {n: float(np.linalg.norm(part.mesh[n] - truth[part.name][n], axis=1).max() * mm)
                          for n in ("jawOpen", "eyeBlink_L") if n in names}
                row["error_vs_truth_mm"] = errors
        out["parts"][part.name] = row
    return out


def _surface_figures(part, skin, names: List[str], mm: float, eyes: Dict[str, np.ndarray], up: np.ndarray) -> Dict:
    import blendcore as bc

    binding = bc.SurfaceBinding(part.mesh.neutral, part.mesh.triangles, skin.neutral, skin.triangles)
    roots = np.flatnonzero(np.asarray(binding.roots, bool))
    F = skin.triangles
    faces = np.asarray(binding.faces)[roots]
    # a root's distance to the lid it is bound to (its triangle), at rest and in every shape: the
    # nearest surface would be the other lid where the lids meet
    rest = _distance_to_own_triangle(part.mesh.neutral[roots], skin.neutral, F[faces])
    drift = 0.0
    for j in range(len(names)):
        now = _distance_to_own_triangle(part.mesh.targets[j][roots], skin.targets[j], F[faces])
        drift = max(drift, float(np.abs(now - rest).max()) * mm)
    through = {blink: through_other_lid(part.mesh.neutral, part.mesh.triangles, part.mesh[blink], skin.neutral,
                                        skin[blink], F, eyes, up, mm)
               for blink in BLINKS if blink in names}
    return {"root_drift_mm": drift, "vertices_through_lid": through}


def _distance_to_own_triangle(points: np.ndarray, V: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The distance of each point to its own triangle (row i of ``triangles``)."""
    import blendcore as bc

    return np.array([bc.closest_points(V, t[None], p[None])[3][0] for p, t in zip(points, triangles)])


def through_other_lid(rest: np.ndarray, part_F: np.ndarray, moved: np.ndarray, skin_rest: np.ndarray,
                      skin_moved: np.ndarray, F: np.ndarray, eyes: Dict[str, np.ndarray], up: np.ndarray,
                      mm: float = 1.0) -> Tuple[int, float]:
    """How many vertices of a lash mesh end up inside the skin of the other lid: each connected
    piece of the mesh belongs to the upper or the lower lid by where its vertices sit against its
    eye's centre (the nearest of ``eyes``) along ``up``; a vertex outside the skin at rest counts
    when, in the shape, it is behind the skin and its closest skin point is on the other side of
    that eye's centre (on the other lid). Returns (that count, the deepest such vertex's depth
    behind the skin, in mm with ``mm`` millimetres per unit).

    Where the lids meet, the roots sit at the contact line and dip under it by a little: ICT-FaceKit's
    own artist-made lashes do so on its own blink (43 vertices, 1.8 mm), so the figure is read
    against the reference's (reference_through_lid)."""
    import blendcore as bc

    n = len(rest)
    parent = np.arange(n)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in part_F:
        for x, y in ((a, b), (a, c)):
            rx, ry = find(x), find(y)
            if rx != ry:
                parent[max(rx, ry)] = min(rx, ry)
    piece = np.array([find(i) for i in range(n)])
    centres = np.stack(list(eyes.values()))
    eye = centres[np.argmin(np.linalg.norm(rest.mean(axis=0) - centres, axis=1))]
    height = (rest - eye) @ up
    upper_piece = {p: height[piece == p].mean() > 0 for p in np.unique(piece)}
    upper = np.array([upper_piece[p] for p in piece])
    outside = _signed_distance(rest, skin_rest, F) > 0
    depth = _signed_distance(moved, skin_moved, F)
    _, _, closest, _ = bc.closest_points(skin_moved, F, moved)
    other = np.where(upper, (closest - eye) @ up < 0, (closest - eye) @ up > 0)
    hit = outside & (depth < 0) & other
    return int(hit.sum()), float(-depth[hit].min() * mm) if hit.any() else 0.0


def _mouth_figures(part, skin, names: List[str], forward: np.ndarray) -> Dict:
    F = skin.triangles
    behind = ~_in_front(part.mesh.neutral, skin.neutral, F, forward)
    out = {}
    for shape in ("mouthClose", "mouthClose+jawOpen"):
        if all(n in names for n in shape.split("+")):
            front = _in_front(_shape(part, shape), _skin_shape(skin, shape), F, forward)
            out[shape] = int((behind & front).sum())
    return {"vertices_out_through_lips": out}


def _skin_shape(skin, name: str) -> np.ndarray:
    if "+" in name:
        return skin.neutral + sum(skin[n] - skin.neutral for n in name.split("+"))
    return skin[name]


def _truth(name: str, character, names: List[str]) -> Dict[str, Dict[str, np.ndarray]]:
    """The ICT identity's parts in every shape, exactly: identity + (expression − neutral)."""
    import blendcore as bc

    reference = bc.reference_rig("ict")
    out = {}
    for source_name, part_name in characters.ICT_PARTS.items():
        ref = reference.part(source_name).mesh
        mine = character.part(part_name).mesh
        out[part_name] = {n: mine.neutral + (ref[n] - ref.neutral) for n in ("jawOpen", "eyeBlink_L") if n in names}
    return out


def reference_through_lid() -> Dict[str, Tuple[int, float]]:
    """The through-the-other-lid figure of ICT-FaceKit's own lashes on its own blinks (mm)."""
    import blendcore as bc

    reference = bc.reference_rig("ict")
    skin = reference.skin.mesh
    eyes = {side: reference.part(f"eyeball_{side}").mesh.neutral.mean(axis=0) for side in ("left", "right")}
    out = {}
    for side, blink in (("left", "eyeBlink_L"), ("right", "eyeBlink_R")):
        lash = reference.part(f"eyelashes_{side}").mesh
        out[blink] = through_other_lid(lash.neutral, lash.triangles, lash[blink], skin.neutral, skin[blink],
                                       skin.triangles, eyes, np.array([0.0, 1.0, 0.0]), 10.0)
    return out


def render(name: str, rig, path: Path) -> None:
    """Front views of the whole character (every part in one mesh): neutral and PICTURED."""
    import blendcore as bc
    from blendcore.preview import render_preview

    offsets = np.cumsum([0] + [p.vertex_count for p in rig.parts])
    V = np.concatenate([p.mesh.neutral for p in rig.parts])
    F = np.concatenate([p.mesh.triangles + o for p, o in zip(rig.parts, offsets[:-1])])
    shapes = []
    for shape in PICTURED:
        shapes.append(np.concatenate([_shape(p, shape) if len(p.mesh.names) else p.mesh.neutral for p in rig.parts]))
    merged = bc.BlendshapeSet.from_triangles(V, F, list(PICTURED), np.stack(shapes))
    path.parent.mkdir(parents=True, exist_ok=True)
    render_preview(path, merged, shapes=list(PICTURED), dpi=110)


def render_closeups(rig, report, path: Path) -> None:
    """Close front views: the left eye on neutral and eyeBlink_L (the lashes), the mouth on
    neutral and jawOpen (the teeth and tongue): every part's triangles near there."""
    import blendcore as bc
    from blendcore.preview import render_preview

    reference = bc.reference_rig("ict").in_units(report.reference_meters_per_unit)
    corr = report.correspondence
    offsets = np.cumsum([0] + [p.vertex_count for p in rig.parts])
    V = np.concatenate([p.mesh.neutral for p in rig.parts])
    F = np.concatenate([p.mesh.triangles + o for p, o in zip(rig.parts, offsets[:-1])])

    def place(x):
        return float(corr.scale) * np.asarray(corr.rotation) @ x + np.asarray(corr.translation)

    eye = place(reference.part("eyeball_left").mesh.neutral.mean(axis=0))
    mouth = place(reference.part("lower_teeth").mesh.neutral.mean(axis=0))
    radius = 0.03 / report.reference_meters_per_unit * float(corr.scale)  # 3 cm of the reference
    for label, centre, shape in (("eye", eye, "eyeBlink_L"), ("mouth", mouth, "jawOpen")):
        keep = np.linalg.norm(V[F].mean(axis=1) - centre, axis=1) < radius
        used, local = np.unique(F[keep], return_inverse=True)
        moved = np.concatenate([p.mesh[shape] if len(p.mesh.names) else p.mesh.neutral for p in rig.parts])
        crop = bc.BlendshapeSet.from_triangles(V[used], local.reshape(-1, 3), [shape], moved[used][None])
        render_preview(path.with_name(f"{path.stem}_{label}.png"), crop, shapes=[shape], dpi=110)


def markdown(results: Sequence[Dict], machine: str) -> str:
    own = reference_through_lid()
    lines = ["# Whole characters: the parts moving with the face (issue 21)", "",
             f"`python benchmarks/character_parts.py` on {machine}; reference `ict` (53 shapes). "
             "Distances in mm; a dash where a figure does not apply.", "",
             "Lashes through a lid: on each blink, the lash vertices that end up behind the skin of the other lid, "
             "and the deepest (mm). ICT-FaceKit's own lashes on its own blinks: "
             + ", ".join(f"{b} {own[b][0]} ({own[b][1]:.2f} mm)" for b in BLINKS) + ".", ""]
    for r in results:
        s = r["seconds"]
        lines += [f"## {r['name']} ({r['vertices']} vertices, skin {r['skin_vertices']})", "",
                  f"Fit {s['fit']:.2f} s, skin transfer {s['setup'] + s['transfer']:.2f} s, parts {s['parts']:.2f} s "
                  f"(all {r['total_seconds']:.2f} s).", ""]
        if r["warnings"]:
            lines += ["Warnings: " + "; ".join(r["warnings"]), ""]
        lines += ["| part | kind | found by | moves up to | jawOpen: rigid residual / angle (ref) | "
                  "eyes: motion where ref still | lashes: root drift / through a lid (L, R blink) | "
                  "teeth out through the lips (mouthClose, +jawOpen) | error vs truth (jawOpen, blink) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for part, row in r["parts"].items():
            def get(key, fmt="{:.3f}"):
                return fmt.format(row[key]) if key in row else "–"
            jaw = (f"{row['jaw_rigid_residual_mm']:.4f} / {row['jaw_angle_deg']:.2f}° "
                   f"({row['reference_jaw_angle_deg']:.2f}°)") if "jaw_rigid_residual_mm" in row else "–"
            lash = "–"
            if "root_drift_mm" in row:
                through = row["vertices_through_lid"]
                lash = f"{row['root_drift_mm']:.3f} / " + ", ".join(
                    f"{through[b][0]} ({through[b][1]:.2f})" if b in through else "–" for b in BLINKS)
            mouth = "–"
            if "vertices_out_through_lips" in row:
                m = row["vertices_out_through_lips"]
                mouth = f"{m.get('mouthClose', '–')}, {m.get('mouthClose+jawOpen', '–')}"
            truth = "–"
            if "error_vs_truth_mm" in row:
                e = row["error_vs_truth_mm"]
                truth = f"{e.get('jawOpen', float('nan')):.2f}, {e.get('eyeBlink_L', float('nan')):.2f}"
            lines.append(f"| {part} | {row['kind'] or 'not placed'} | {row['how']} | {get('max_motion_mm', '{:.2f}')} | "
                         f"{jaw} | {get('eye_motion_where_reference_still_mm')} | {lash} | {mouth} | {truth} |")
        lines.append("")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--images", type=Path, default=REPO / "docs" / "images" / "characters")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results")
    parser.add_argument("--characters", nargs="*", default=list(CHARACTERS))
    args = parser.parse_args(argv)
    import blendcore as bc

    results = []
    for name in args.characters:
        result = measure(name)
        results.append(result)
        print(f"{name}: parts {result['seconds']['parts']:.2f} s, fit {result['seconds']['fit']:.2f} s", flush=True)
        character = characters.build(name)
        rig, report = bc.transfer_rig("ict", character, shapes=[s for s in ("jawOpen", "eyeBlink_L", "mouthClose")])
        render(name, rig, args.images / f"{name}.png")
        render_closeups(rig, report, args.images / f"{name}.png")
    machine = f"{platform.machine()}, {platform.python_version()}, 2 shared cores"
    text = markdown(results, machine)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "character_parts.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
