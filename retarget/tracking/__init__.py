"""Tracking: points in high-speed video to metres and their derivatives.

readers (one reader per recording format, capture times) → trackers and markers (template, marker-centred, ArUco,
Lucas-Kanade) → calibration (pixels → metres, lens) → smoothing (velocity, acceleration, jerk on the real times) →
impact (validation measures, comparison with a simulated fall); pipeline.track_video runs them as `retarget track`.
"""
