"""Blendshape animation in glTF 2.0: one ``animation`` with a ``weights`` channel on the rig's
mesh node, and reading it back.

Written (by :func:`add_weights_animation`, called by ``write_gltf(..., animation=)``):

- sampler ``input``: float32 ``(T,)`` times in seconds, ``frame / fps`` (frame ``start_frame
  + i``), with ``min``/``max`` as the spec requires;
- sampler ``output``: float32 ``(T · k,)`` SCALAR, frame by frame the weights of the mesh's k
  morph targets in the mesh's order (``mesh.extras.targetNames``; a rig shape the animation
  does not animate is 0), ``interpolation: LINEAR``;
- ``animation.extras``: ``blendcoreFps`` and ``blendcoreStartFrame``, since glTF has no frame
  rate (a reader without them derives the rate from the key times).

glTF's ``weights`` channel animates every morph target of the node's mesh at once; the names
are matched to the rig's target names before writing (an animated name the rig lacks is a
ValueError). Blender's importer turns the keys into shape-key F-curves at ``time × the scene's
frame rate`` (see docs/animation.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from ..animation.shape_animation import ShapeAnimation
from ..rig import RigFileError

PathLike = Union[str, Path]
FPS_KEY = "blendcoreFps"
START_FRAME_KEY = "blendcoreStartFrame"
FLOAT = 5126


def add_weights_animation(doc: Any, blob: bytearray, target_names: Sequence[str], animation: ShapeAnimation,
                          node: int = 0, name: str = "blendshapes", nodes: Optional[Sequence[int]] = None) -> None:
    """Append to the pygltflib document ``doc`` (and its binary buffer ``blob``, extended in
    place) an animation of the morph-target weights of node ``node``'s mesh, whose targets are
    ``target_names`` (see the module docstring). ``nodes``: several nodes whose meshes all have
    the targets ``target_names`` in that order (a character's parts): one channel per node, each
    with its own sampler, every sampler reading the same key times and weights accessors, so
    one weight curve drives every part."""
    import pygltflib as g

    if not isinstance(animation, ShapeAnimation):
        raise ValueError(f"animation must be a ShapeAnimation, got {type(animation).__name__}")
    if not target_names:
        raise ValueError("animation: the rig has no blendshapes to animate")
    weights = animation.weights_for(target_names).astype(np.float32)
    times = animation.times.astype(np.float32)
    if np.any(np.diff(times) <= 0):
        raise ValueError(f"animation: {animation.fps:g} fps is too fine for float32 key times at frame "
                         f"{animation.end_frame} (glTF stores times as float32 seconds)")

    def add_view(data: np.ndarray) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        blob.extend(b"\0" * (-len(blob) % 4))
        doc.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(raw)))
        blob.extend(raw)
        return len(doc.bufferViews) - 1

    doc.accessors.append(g.Accessor(bufferView=add_view(times), componentType=FLOAT, count=int(times.size),
                                    type="SCALAR", min=[float(times.min())], max=[float(times.max())]))
    input_index = len(doc.accessors) - 1
    doc.accessors.append(g.Accessor(bufferView=add_view(weights.reshape(-1)), componentType=FLOAT,
                                    count=int(weights.size), type="SCALAR"))
    output_index = len(doc.accessors) - 1
    blob.extend(b"\0" * (-len(blob) % 4))
    doc.buffers[0].byteLength = len(blob)
    targets = [node] if nodes is None else list(nodes)
    doc.animations.append(g.Animation(
        name=name,
        samplers=[g.AnimationSampler(input=input_index, output=output_index, interpolation="LINEAR")
                  for _ in targets],
        channels=[g.AnimationChannel(sampler=i, target=g.AnimationChannelTarget(node=n, path="weights"))
                  for i, n in enumerate(targets)],
        extras={FPS_KEY: animation.fps, START_FRAME_KEY: animation.start_frame}))


def read_gltf_animation(path: PathLike, animation: Union[None, int, str] = None) -> ShapeAnimation:
    """The morph-target weight animation of a ``.gltf``/``.glb`` file as a ShapeAnimation with
    the mesh's target names: the first animation with a ``weights`` channel, or ``animation``
    (an index or name). Key times must be evenly spaced (as blendcore writes them); the frame
    rate and first frame come from ``animation.extras`` when blendcore wrote them, else from
    the key spacing. RigFileError naming the file and the problem otherwise."""
    from .gltf import _load_document, _Reader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    doc = _load_document(path)
    animations = list(doc.animations or [])
    if isinstance(animation, str):
        picked = [a for a in animations if a.name == animation]
        if not picked:
            raise RigFileError(path, f"no animation called {animation!r}")
        candidates = picked
    elif isinstance(animation, int):
        if not 0 <= animation < len(animations):
            raise RigFileError(path, f"no animation {animation} (the file has {len(animations)})")
        candidates = [animations[animation]]
    else:
        candidates = animations
    try:
        for anim in candidates:
            for channel in anim.channels or []:
                if channel.target is not None and channel.target.path == "weights":
                    return _channel_animation(path, doc, _Reader(path, doc), anim, channel)
    except (TypeError, AttributeError, KeyError, IndexError, OverflowError) as err:
        # pygltflib checks no types: a structure that is not glTF's surfaces here
        raise RigFileError(path, f"malformed glTF animation ({type(err).__name__}: {err})") from None
    raise RigFileError(path, "the file has no animation of morph-target weights")


def _channel_animation(path: Path, doc: Any, reader: Any, anim: Any, channel: Any) -> ShapeAnimation:
    try:
        sampler = anim.samplers[channel.sampler]
        node = doc.nodes[channel.target.node]
        mesh = doc.meshes[node.mesh]
    except (TypeError, IndexError):
        raise RigFileError(path, "the weights channel names a sampler, node or mesh that does not exist") from None
    if (sampler.interpolation or "LINEAR") not in ("LINEAR", "STEP"):
        raise RigFileError(path, f"{sampler.interpolation} weight keys are not supported (LINEAR or STEP)")
    times = reader.accessor(sampler.input).reshape(-1)
    values = reader.accessor(sampler.output).reshape(-1)
    target_count = len((mesh.primitives or [None])[0].targets or []) if mesh.primitives else 0
    if target_count == 0 or values.size != times.size * target_count:
        raise RigFileError(path, f"the weights sampler has {values.size} values for {times.size} keys and "
                                 f"{target_count} morph targets")
    extras = mesh.extras if isinstance(mesh.extras, dict) else {}
    names = list(extras.get("targetNames") or [])
    if len(names) != target_count:
        names = [f"target_{i}" for i in range(target_count)]
    if times.size == 0 or not np.isfinite(times).all() or np.any(np.diff(times) <= 0):
        raise RigFileError(path, "the weight keys' times must be finite and strictly increasing")
    if not np.isfinite(values).all():
        raise RigFileError(path, "the weight keys hold NaN or inf")
    info = anim.extras if isinstance(anim.extras, dict) else {}
    recorded, start = info.get(FPS_KEY), info.get(START_FRAME_KEY)
    fps: Optional[float] = None
    if isinstance(recorded, (int, float)) and not isinstance(recorded, bool) and np.isfinite(recorded) and recorded > 0:
        fps = float(recorded)
    if isinstance(start, bool) or not isinstance(start, int) or abs(start) > 10**12:
        start = None
    if fps is None:
        if times.size < 2:
            raise RigFileError(path, "one key gives no frame rate (and the file does not record one)")
        fps = 1.0 / float(np.median(np.diff(times)))
    frames = times * fps
    if start is None:
        if not abs(float(frames[0])) <= 10**12:
            raise RigFileError(path, "the first weight key lies beyond any frame number")
        start = int(round(float(frames[0])))
    expected = start + np.arange(times.size)
    tolerance = 1e-3 + 2 * float(np.spacing(np.float32(np.abs(times).max()))) * fps  # float32 key times
    if np.abs(frames - expected).max() > tolerance:
        raise RigFileError(path, "the weight keys are not evenly spaced frames; blendcore reads uniformly sampled "
                                 "animation")
    return ShapeAnimation(values.reshape(times.size, target_count), tuple(names), float(fps), int(start))
