"""Map a mocap skeleton's joint names onto canonical human keypoints.

Recognised from the names (after dropping a namespace prefix such as ``mixamorig:`` and ignoring case,
``_``, ``-``, ``.`` and spaces): LAFAN1/Ubisoft, CMU, Mixamo and the Biovision/MotionBuilder style (where
``LeftShoulder`` is the upper arm when there is no ``LeftArm``, and ``LeftHip`` the thigh). A user mapping
file (JSON ``{"keypoint": "joint name"}``) overrides any entry.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from retarget.errors import RetargetError

# keypoint -> candidate joint names in order of preference (normalised: lowercase, no separators).
# "{L}arm" before "{L}shoulder": where a "LeftArm" exists, "LeftShoulder" is the clavicle (LAFAN1, CMU,
# Mixamo); where it does not (Biovision, with "LeftCollar"), "LeftShoulder" is the upper arm.
_SIDE = {
    "shoulder": ["{L}arm", "{L}upperarm", "{l}humerus", "{L}shoulder"],
    "elbow": ["{L}forearm", "{L}lowerarm", "{L}elbow", "{l}radius"],
    "wrist": ["{L}hand", "{L}wrist"],
    "hip": ["{L}upleg", "{L}upperleg", "{L}thigh", "{L}hip", "{l}femur"],
    "knee": ["{L}leg", "{L}lowerleg", "{L}shin", "{L}knee", "{L}calf", "{l}tibia"],
    "ankle": ["{L}foot", "{L}ankle"],
    "toe": ["{L}toebase", "{L}toe", "{L}toes", "{L}ball", "{L}footend"],
}
_CENTRE = {
    "pelvis": ["hips", "pelvis", "hip", "root"],
    "chest": ["spine3", "spine2", "chest2", "upperchest", "spine1", "chest", "spine"],
    "neck": ["neck", "neck1", "neck2"],
    "head": ["head"],
    "head_top": ["headend", "headtopend", "headtop"],
}
_SIDE_NAMES = {"l": ("left", "l"), "r": ("right", "r")}
REQUIRED = ("pelvis", "head", "l_shoulder", "l_elbow", "l_wrist", "l_hip", "l_knee", "l_ankle",
            "r_shoulder", "r_elbow", "r_wrist", "r_hip", "r_knee", "r_ankle")
OPTIONAL = ("chest", "neck", "head_top", "l_toe", "r_toe")
KEYPOINTS = REQUIRED + OPTIONAL


def normalise(name: str) -> str:
    """Joint name without namespace prefix, case and separators: 'mixamorig:Left_Arm' → 'leftarm'."""
    name = name.rsplit(":", 1)[-1].rsplit("|", 1)[-1]
    return re.sub(r"[\s_\-.]", "", name.lower())


def _candidates(key: str) -> list[str]:
    if key in _CENTRE:
        return _CENTRE[key]
    side, part = key.split("_", 1)
    long, short = _SIDE_NAMES[side]
    return [c.replace("{L}", p).replace("{l}", short) for c in _SIDE[part] for p in (long, short)]


def map_skeleton(names: tuple[str, ...], mapping_file: str | Path | None = None, *,
                 source: str | Path | None = None) -> dict[str, int]:
    """Keypoint → joint index for a skeleton's joint `names`. Raises `RetargetError` listing what could
    not be placed and how to write a mapping file."""
    index = {}
    for i, n in enumerate(names):
        index.setdefault(normalise(n), i)
    out: dict[str, int] = {}
    for key in KEYPOINTS:
        for cand in _candidates(key):
            if cand in index:
                out[key] = index[cand]
                break
    if mapping_file is not None:
        from retarget.io import read_json

        path = Path(mapping_file)
        user = read_json(path, "mapping file")
        if not isinstance(user, dict):
            raise RetargetError("a mapping file is a JSON object {keypoint: joint name}", file=path)
        for key, joint in user.items():
            if key not in KEYPOINTS:
                raise RetargetError(f"unknown keypoint {key!r}", file=path,
                                    fix=f"keypoints are: {', '.join(KEYPOINTS)}")
            if joint not in names:
                raise RetargetError(f"keypoint {key!r} names joint {joint!r}, which the skeleton lacks",
                                    file=path, fix=f"joints in the file: {', '.join(names)}")
            out[key] = names.index(joint)
    missing = [k for k in REQUIRED if k not in out]
    if missing:
        used = set(out.values())
        unplaced = [n for i, n in enumerate(names) if i not in used and not n.endswith("_End")]
        example = json.dumps({k: "<joint name>" for k in missing[:3]})
        raise RetargetError(
            f"unknown skeleton: cannot place keypoints {', '.join(missing)}; joints not placed: "
            f"{', '.join(unplaced)}", file=source,
            fix=f"write a mapping file (JSON, keypoint → joint name), e.g. {example}, and pass it with "
                "--mapping FILE")
    return out
