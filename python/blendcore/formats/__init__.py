"""Rig file formats: OBJ folders (``obj_folder``), glTF 2.0 morph targets (``gltf``) and USD
blend shapes (``usd``), with ``rig_io`` choosing one by the path's extension. Each reader returns
a :class:`blendcore.BlendshapeSet`; each writer is atomic."""

from .rig_io import read_blendshapes, rig_format, write_blendshapes

__all__ = ["read_blendshapes", "rig_format", "write_blendshapes"]
