"""The human fall recordings shipped in mocap_data/ (see its manifest.json)."""

from __future__ import annotations

import json
from pathlib import Path

from retarget.errors import RetargetError
from retarget.io import shipped_dir

MOCAP_DIR = shipped_dir("mocap")
DEFAULT_CLIP = "cmu_90_16_fall_on_face_crop_120fps.bvh"


def manifest() -> list[dict]:
    """The clips of mocap_data/manifest.json."""
    return json.loads((MOCAP_DIR / "manifest.json").read_text())["clips"]


def shipped_clip(name: str = DEFAULT_CLIP) -> Path:
    """Path of a shipped clip by file name."""
    path = MOCAP_DIR / name
    if not path.is_file():
        raise RetargetError(f"no shipped clip {name!r}", fix=f"use one of {', '.join(c['file'] for c in manifest())}")
    return path
