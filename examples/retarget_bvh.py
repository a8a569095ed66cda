"""Retarget a human fall (BVH) onto the NAO: find the falls, retarget the first, save and export it."""

import sys

from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget_fall
from retarget.retargeting.sequence import export_sequence, save_sequence
from retarget.robots.model import load_robot

path = sys.argv[1] if len(sys.argv) > 1 else shipped_clip()
motion = load_motion(path)  # units and up axis detected, floor at z = 0
run = retarget_fall(motion, load_robot("nao"), fall_index=0, backend="placo")
for f in run.falls:
    print(f"fall {f.index}: {f.onset_s:.2f} s, impact {f.impact_s:.2f} s on {f.first_contact}")
seq, quality = run.sequence, run.quality
print(f"frames {run.first}..{run.last - 1}: {len(seq.times)} frames over {seq.duration:.2f} s; mean keypoint error "
      f"{quality.keypoint_error.mean:.3f} m; {quality.joint_limit_violations} joint-limit violations; "
      f"{len(seq.keyframes)} keyframes")
save_sequence(seq, "out/example_fall.json")
export_sequence(seq, "out/example_fall.csv")
export_sequence(seq, "out/example_fall.naoqi.json")  # ALMotion.angleInterpolation(names, angleLists, timeLists)
print("wrote out/example_fall.json, .csv and .naoqi.json")
