"""Headless preview images of rigs (matplotlib, Agg backend): a grid with the neutral and the
targets, shaded, seen from the front (orthographic along −z, y up, as ICT-FaceKit), and with a
second rig to compare, its shapes and a per-vertex error heat map (distance between matching
vertices) with a colour bar."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

from ._atomic import atomic_path
from .rig import BlendshapeSet, RigFileError

PathLike = Union[str, Path]
# Orthographic cameras: (screen-right, screen-up, towards-the-viewer) as rows of a rotation
# (right-handed, so counter-clockwise triangles seen from the camera stay counter-clockwise).
VIEWS = {
    "front": np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]),    # camera on +z, y up
    "side": np.array([[0, 0, -1.0], [0, 1, 0], [1, 0, 0]]),    # camera on +x (the mesh's left), y up
    "top": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),     # camera on +y, looking down
}


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg")


def _pyplot():
    """matplotlib.pyplot on the headless Agg backend (MissingExtraError naming the extra without it)."""
    try:
        import matplotlib
    except ImportError as err:
        from .formats.usd import MissingExtraError
        raise MissingExtraError("previews need matplotlib: pip install 'blendcore[preview]'") from err

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _check_view(view: str) -> None:
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")


def _image_path(path: PathLike) -> Path:
    """``path`` as a Path, or a RigFileError when its extension is not an image format."""
    path = Path(path)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise RigFileError(path, f"unknown image extension {path.suffix or '(none)'} (use .png, .jpg, .pdf or .svg)")
    return path


def _save_figure(plt, fig, path: Path) -> None:
    """Write ``fig`` to ``path`` atomically, in the format its extension names, and close it."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=path.suffix.lower().lstrip(".").replace("jpg", "jpeg"))
    finally:
        plt.close(fig)


def _project(vertices: np.ndarray, view: str) -> Tuple[np.ndarray, np.ndarray]:
    camera = vertices @ VIEWS[view].T
    return camera[:, :2], camera[:, 2]


def _draw(ax, vertices: np.ndarray, triangles: np.ndarray, view: str, values: Optional[np.ndarray] = None,
          cmap=None, norm=None, title: str = "") -> None:
    from matplotlib.collections import PolyCollection

    xy, depth = _project(vertices, view)
    tri_xy = xy[triangles]
    # Screen-space facing: keep triangles whose projected winding is counter-clockwise (front faces).
    e1 = tri_xy[:, 1] - tri_xy[:, 0]
    e2 = tri_xy[:, 2] - tri_xy[:, 0]
    facing = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0
    p = vertices[triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    light = VIEWS[view].T @ np.array([0.35, 0.45, 1.0])
    light /= np.linalg.norm(light)
    shade = np.clip(np.abs(normal @ light), 0.0, 1.0)
    order = np.argsort(depth[triangles].mean(axis=1))
    order = order[facing[order]]
    if values is None:
        base = np.array([0.86, 0.80, 0.74])
        colours = np.clip(base[None] * (0.25 + 0.75 * shade[order, None]), 0, 1)
        colours = np.concatenate([colours, np.ones((len(order), 1))], axis=1)
    else:
        face_values = values[triangles].mean(axis=1)
        colours = cmap(norm(face_values[order]))
        colours[:, :3] *= (0.55 + 0.45 * shade[order, None])
    ax.add_collection(PolyCollection(tri_xy[order], facecolors=colours, edgecolors="none", antialiased=False))
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = 0.03 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)


def _pick(rig: BlendshapeSet, shapes: Optional[Sequence[str]], max_shapes: int) -> List[str]:
    names = list(shapes) if shapes is not None else list(rig.names)
    missing = [n for n in names if n not in rig.names]
    if missing:
        raise KeyError(f"no target called {', '.join(missing)}")
    return names[:max_shapes]


def render_preview(path: PathLike, rig: BlendshapeSet, compare: Optional[BlendshapeSet] = None,
                   shapes: Optional[Sequence[str]] = None, max_shapes: int = 7, view: str = "front",
                   labels: Tuple[str, str] = ("rig", "compare"), dpi: int = 110,
                   displacement: bool = False) -> List[str]:
    """Write a PNG preview of ``rig`` to ``path`` (atomically) and return the shape names shown.

    Without ``compare`` the image is one row: neutral, then up to ``max_shapes`` targets.
    With ``compare`` (a rig or mesh with the same vertex count) there are three rows: ``rig``,
    ``compare``, and the per-vertex distance ``|rig − compare|`` as a heat map with one colour
    bar for all panels, for the neutral and every target name both have (or, when ``compare``
    has no targets, ``rig``'s targets against ``compare``'s neutral). With ``displacement`` the
    heat map shows how much the *displacements* from each rig's own neutral differ,
    ``|(rig − rig.neutral) − (compare − compare.neutral)|``: the check for a transferred rig,
    whose identity differs from the reference's.
    """
    path = _image_path(path)
    plt = _pyplot()
    from matplotlib import colors

    _check_view(view)
    names = _pick(rig, shapes, max_shapes)
    tri = np.asarray(rig.triangles)
    columns: List[Tuple[str, np.ndarray, Optional[np.ndarray]]] = [("neutral", rig.neutral, None)]
    if compare is not None:
        if compare.vertex_count != rig.vertex_count:
            raise ValueError(f"cannot compare a rig of {rig.vertex_count} vertices with one of "
                             f"{compare.vertex_count} (per-vertex errors need the same vertices)")
        columns = [("neutral", rig.neutral, compare.neutral)]
        if len(compare):
            common = [n for n in names if n in compare.names]
            columns += [(n, rig[n], compare[n]) for n in common]
        else:
            columns += [(n, rig[n], compare.neutral) for n in names]
    else:
        columns += [(n, rig[n], None) for n in names]
    rows = 1 if compare is None else 3
    cols = len(columns)
    fig = plt.figure(figsize=(2.3 * cols + (0.8 if compare is not None else 0), 2.6 * rows), dpi=dpi)
    grid = fig.add_gridspec(rows, cols + (1 if compare is not None else 0),
                            width_ratios=[1] * cols + ([0.06] if compare is not None else []))
    if compare is None:
        errors = []
    elif displacement:
        errors = [np.linalg.norm((a - rig.neutral) - (b - compare.neutral), axis=1) for _, a, b in columns]
    else:
        errors = [np.linalg.norm(a - b, axis=1) for _, a, b in columns]
    vmax = max([float(e.max()) for e in errors] + [1e-12]) if errors else 1.0
    cmap = plt.get_cmap("inferno")
    norm = colors.Normalize(vmin=0.0, vmax=vmax)
    for c, (name, a, b) in enumerate(columns):
        _draw(fig.add_subplot(grid[0, c]), a, tri, view, title=f"{labels[0]}: {name}" if compare is not None else name)
        if compare is not None and b is not None:
            _draw(fig.add_subplot(grid[1, c]), b, tri, view, title=f"{labels[1]}: {name}")
            e = errors[c]
            _draw(fig.add_subplot(grid[2, c]), a, tri, view, values=e, cmap=cmap, norm=norm,
                  title=f"{'displacement ' if displacement else ''}error {name}\nmax {e.max():.3g}, mean {e.mean():.3g}")
    if compare is not None:
        bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=fig.add_subplot(grid[2, cols]))
        bar.set_label("difference of displacements (mesh units)" if displacement
                      else "per-vertex distance (mesh units)", fontsize=8)
    fig.tight_layout()
    _save_figure(plt, fig, path)
    return [name for name, _, _ in columns]


def fit_residuals(source_V: np.ndarray, source_F: np.ndarray, fitted_reference: np.ndarray) -> np.ndarray:
    """(n_r,) distance from every vertex of the fitted reference to the source surface (source
    units): how well the correspondence fit lies on the source."""
    from . import closest_points

    return np.asarray(closest_points(source_V, source_F, fitted_reference)[3], dtype=np.float64)


def render_fit_preview(path: PathLike, source: BlendshapeSet, correspondence, view: str = "front",
                       dpi: int = 110, label: str = "source", unit: str = "source units") -> dict:
    """Write an image of a correspondence fit to ``path`` (atomically): the source (vertices the
    reference does not cover in blue), the fitted reference drawn over the source and coloured
    by its distance to the source surface, and the same from the side. Returns
    ``{"median": …, "p95": …, "max": …}`` of those distances (source units)."""
    path = _image_path(path)
    plt = _pyplot()
    from matplotlib import colors

    _check_view(view)
    fitted = np.asarray(correspondence.fitted_reference, dtype=np.float64)
    faces = np.asarray(correspondence.reference_faces, dtype=np.int64)
    covered = np.asarray(correspondence.covered, dtype=bool)
    if covered.shape != (source.vertex_count,):
        raise ValueError(f"the correspondence covers {covered.shape[0]} source vertices, the source has "
                         f"{source.vertex_count} (was it fitted for this mesh?)")
    tri = np.asarray(source.triangles)
    residual = fit_residuals(source.neutral, tri, fitted)
    stats = {"median": float(np.median(residual)), "p95": float(np.percentile(residual, 95)),
             "max": float(residual.max())}
    vmax = max(stats["p95"] * 2.0, 1e-12)
    cmap = plt.get_cmap("inferno")
    norm = colors.Normalize(vmin=0.0, vmax=vmax)
    side = "side" if view != "side" else "front"
    fig = plt.figure(figsize=(3 * 2.6 + 0.8, 3.1), dpi=dpi)
    grid = fig.add_gridspec(1, 4, width_ratios=[1, 1, 1, 0.06])
    uncovered = (~covered).astype(np.float64)
    blue = colors.ListedColormap([(0.86, 0.80, 0.74), (0.25, 0.45, 0.85)])
    _draw(fig.add_subplot(grid[0, 0]), source.neutral, tri, view, values=uncovered, cmap=blue,
          norm=colors.Normalize(0.0, 1.0),
          title=f"{label}\n{covered.mean():.1%} covered (blue: not)")
    _draw(fig.add_subplot(grid[0, 1]), fitted, faces, view, values=residual, cmap=cmap, norm=norm,
          title=f"fitted reference ({view})\nmedian {stats['median']:.3g}, 95% {stats['p95']:.3g}")
    _draw(fig.add_subplot(grid[0, 2]), fitted, faces, side, values=residual, cmap=cmap, norm=norm,
          title=f"fitted reference ({side})\nmax {stats['max']:.3g}")
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=fig.add_subplot(grid[0, 3]))
    bar.set_label(f"distance to the {label} surface ({unit})", fontsize=8)
    fig.tight_layout()
    _save_figure(plt, fig, path)
    return stats


# --- animation --------------------------------------------------------------------------
ANIMATION_SUFFIXES = IMAGE_SUFFIXES + (".gif", ".mp4")


def animation_frame_positions(rig: BlendshapeSet, animation, rows: Sequence[int]) -> np.ndarray:
    """float64 ``(len(rows), n, 3)``: the rig's linear blend ``neutral + Σ_j w_j (target_j −
    neutral)`` at the given rows (0-based frame rows) of ``animation`` (its names must be rig
    shapes; inbetweens are not applied)."""
    weights = animation.weights_for(rig.names)[list(rows)]
    deltas = rig.deltas.reshape(len(rig), -1)
    return (rig.neutral.reshape(1, -1) + weights @ deltas).reshape(len(rows), rig.vertex_count, 3)


def write_animation_preview(rig: BlendshapeSet, animation, path: PathLike, frames: Optional[Sequence[int]] = None,
                            view: str = "front", dpi: int = 90, count: int = 12) -> List[int]:
    """Write a preview of ``animation`` (a :class:`~blendcore.animation.ShapeAnimation` of
    ``rig``'s shapes) played on ``rig`` to ``path``, atomically, and return the frame numbers
    shown. Headless (matplotlib's Agg backend), drawn with the same renderer as
    :func:`render_preview`.

    - ``.png``/``.jpg``/``.pdf``/``.svg``: a contact sheet of ``frames`` (frame numbers; default
      ``count`` evenly spaced frames from the first to the last), 6 to a row, each titled with
      its frame and time;
    - ``.gif``: every frame of ``frames`` (default: every frame of the animation, at most 240
      evenly spaced) at the animation's fps, through matplotlib's PillowWriter;
    - ``.mp4``: the same through ffmpeg, only when matplotlib finds ffmpeg (otherwise a
      ValueError naming ``.gif`` and ``.png`` as alternatives).

    ValueError for a frame outside the animation, an animated name the rig lacks, or another
    extension. A frame costs about 0.2 s to draw on the 9,409-vertex ICT face (2-core machine):
    a 240-frame GIF takes under a minute."""
    plt = _pyplot()

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise RigFileError(path, f"unknown extension {suffix or '(none)'} for an animation preview (use .png for "
                                 "a contact sheet, .gif or .mp4 for a movie)")
    _check_view(view)
    movie = suffix in (".gif", ".mp4")
    if suffix == ".mp4":
        from matplotlib import animation as mpl_animation
        if not mpl_animation.writers.is_available("ffmpeg"):
            raise ValueError(f"{path}: writing .mp4 needs ffmpeg, which is not installed; write .gif (Pillow) "
                             "or a .png contact sheet instead")
    if frames is None:
        if movie:
            shown = min(animation.frame_count, 240)
        else:
            shown = min(animation.frame_count, count)
        rows = np.unique(np.round(np.linspace(0, animation.frame_count - 1, shown)).astype(int)).tolist()
    else:
        wanted = [int(f) for f in frames]
        outside = [f for f in wanted if not animation.start_frame <= f <= animation.end_frame]
        if outside or not wanted:
            raise ValueError(f"frames must be frame numbers of the animation ({animation.start_frame} to "
                             f"{animation.end_frame}), got {outside or 'none'}")
        rows = [f - animation.start_frame for f in wanted]
    positions = animation_frame_positions(rig, animation, rows)
    tri = np.asarray(rig.triangles)
    numbers = [animation.start_frame + r for r in rows]

    def title(i: int) -> str:
        return f"frame {numbers[i]}  ({numbers[i] / animation.fps:.2f} s)"

    if not movie:
        cols = min(6, len(rows))
        lines = -(-len(rows) // cols)
        fig = plt.figure(figsize=(2.3 * cols, 2.6 * lines), dpi=dpi)
        for i in range(len(rows)):
            _draw(fig.add_subplot(lines, cols, i + 1), positions[i], tri, view, title=title(i))
        fig.tight_layout()
        _save_figure(plt, fig, path)
        return numbers

    from matplotlib import animation as mpl_animation

    fig = plt.figure(figsize=(3.2, 3.6), dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)

    def draw(i: int):
        ax.clear()
        _draw(ax, positions[i], tri, view, title=title(i))
        return []

    movie_fps = animation.fps * len(rows) / max(1, rows[-1] - rows[0] + 1) if len(rows) > 1 else animation.fps
    player = mpl_animation.FuncAnimation(fig, draw, frames=len(rows), blit=False, repeat=False)
    writer = (mpl_animation.PillowWriter(fps=movie_fps) if suffix == ".gif"
              else mpl_animation.FFMpegWriter(fps=movie_fps))
    try:
        with atomic_path(path) as tmp:
            player.save(str(tmp), writer=writer)
    finally:
        plt.close(fig)
    return numbers
