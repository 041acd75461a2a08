"""Rig file formats: OBJ folders (``obj_folder``), glTF 2.0 morph targets (``gltf``) and USD
blend shapes (``usd``), with ``rig_io`` choosing one by the path's extension. Each reader returns
a :class:`blendcore.BlendshapeSet`; each writer is atomic. ``character_io`` reads and writes
characters of several parts (OBJ groups, glTF mesh nodes, USD Mesh prims)."""

from .character_io import read_character, write_character
from .rig_io import read_blendshapes, rig_format, write_blendshapes

__all__ = ["read_blendshapes", "read_character", "rig_format", "write_blendshapes", "write_character"]
