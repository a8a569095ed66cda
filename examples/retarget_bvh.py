"""Retarget a human fall (BVH) onto the NAO: find the falls, retarget the first, save and export it."""

import sys

from retarget.mocap.falls import choose_fall, find_falls
from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget
from retarget.retargeting.sequence import export_sequence, save_sequence
from retarget.robots.model import load_robot

path = sys.argv[1] if len(sys.argv) > 1 else shipped_clip()
motion = load_motion(path)  # units and up axis detected, floor at z = 0
falls = find_falls(motion)
for f in falls:
    print(f"fall {f.index}: {f.onset_s:.2f} s, impact {f.impact_s:.2f} s on {f.first_contact}")
first, last = choose_fall(motion, falls, index=0)
seq = retarget(motion, load_robot("nao"), first, last, backend="placo")
d = seq.diagnostics
print(f"{len(seq.times)} frames over {seq.duration:.2f} s; mean keypoint error {d['keypoint_error_m']['mean']:.3f} m; "
      f"{d['joint_limit_violations']} joint-limit violations; {len(seq.keyframes)} keyframes")
save_sequence(seq, "out/example_fall.json")
export_sequence(seq, "out/example_fall.csv")
export_sequence(seq, "out/example_fall.naoqi.json")  # ALMotion.angleInterpolation(names, angleLists, timeLists)
print("wrote out/example_fall.json, .csv and .naoqi.json")
