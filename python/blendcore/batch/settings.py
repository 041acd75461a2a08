"""What every head of a batch shares (:class:`BatchSettings`: the reference, the method, the
output format …) and where a head's outputs go (:func:`output_paths`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Dict, Optional, Tuple

#: ``--format`` names and the extension (or none: an OBJ folder) of the rig they write
FORMATS: Dict[str, str] = {"glb": ".glb", "gltf": ".gltf", "usda": ".usda", "usdc": ".usdc", "usd": ".usd",
                           "obj": ""}
REPORT_NAME = "batch_report"


@dataclass(frozen=True)
class BatchSettings:
    """The options every head of a batch shares (picklable: it travels to every worker).

    Attributes:
        reference: the reference rig's path (absolute) or a shipped name (``ict``).
        output_dir: where every output goes (absolute).
        format: a key of :data:`FORMATS`.
        method: the transfer method.
        shapes: only these shapes (None: all).
        units: the heads' unit when neither their file nor the manifest says.
        force: accept fits that measure poor.
        neutral: OBJ-folder reference: the neutral's file name.
        sparse: glTF: sparse accessors (``"auto"``, True, False).
        preview: write a PNG thumbnail of each head's rig.
        save_correspondence: save each fitted correspondence (``.npz``) beside its rig.
        dry_run: check each head (its file, its options) without transferring.
    """

    reference: str
    output_dir: str
    format: str = "glb"
    method: str = "contact-aware"
    shapes: Optional[Tuple[str, ...]] = None
    units: Optional[float] = None
    force: bool = False
    neutral: Optional[str] = None
    sparse: object = "auto"
    preview: bool = False
    save_correspondence: bool = True
    dry_run: bool = False

    def digest(self) -> str:
        """A short hash of what decides a head's outputs (not dry_run): a head done under other
        settings is done again on resume."""
        fields = {k: v for k, v in asdict(self).items() if k not in ("dry_run", "output_dir")}
        return hashlib.sha256(json.dumps(fields, sort_keys=True, default=str).encode()).hexdigest()[:16]


def output_paths(settings: BatchSettings, head_id: str) -> Dict[str, Optional[Path]]:
    """``{"rig", "correspondence", "preview"}``: where a head's outputs go (None: not written)."""
    out = Path(settings.output_dir)
    return {"rig": out / f"{head_id}{FORMATS[settings.format]}",
            "correspondence": out / f"{head_id}.correspondence.npz" if settings.save_correspondence else None,
            "preview": out / f"{head_id}.preview.png" if settings.preview else None}
