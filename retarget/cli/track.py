"""`retarget track`, `track-compare`, `calibrate-camera`, `track-plot`: points in high-speed video.

This module imports neither MuJoCo nor Pinocchio at load time (track-compare imports the simulator when it runs)."""

from __future__ import annotations

from pathlib import Path

import click

from retarget.cli.common import SCENARIO_HELP, load_fall, make_scenario, pair
from retarget.cli.group import cli
from retarget.errors import RetargetError


@cli.command()
@click.argument("video", type=click.Path())
@click.option("--fps", type=float, default=None, help="Capture rate (frames/s); overrides the file's.")
@click.option("--point", "points", multiple=True, help="A point to track: NAME=X,Y (pixels in the first frame).")
@click.option("--points", "points_file", type=click.Path(dir_okay=False), default=None,
              help='JSON file {"name": [x, y], ...} of points to track.')
@click.option("--scale-bar", default=None, help="X1,Y1,X2,Y2,LENGTH_M: two pixels a known distance apart.")
@click.option("--homography", "homography_file", type=click.Path(dir_okay=False), default=None,
              help='JSON {"image_px": [[x, y], ...], "world_m": [[X, Y], ...]}: 4 or more points of the fall plane.')
@click.option("--aruco-id", "aruco_ids", type=int, multiple=True, help="Track this ArUco marker (repeat for several).")
@click.option("--aruco-dict", default="4X4_50", show_default=True, help="ArUco dictionary.")
@click.option("--detect-round", type=int, default=None, help="Find this many bright round markers in the first frame.")
@click.option("--tracker", type=click.Choice(["template", "lk", "aruco"]), default=None,
              help="template (default: fixed key-frame template matching, sub-pixel), lk (Lucas-Kanade from the key "
                   "frame), aruco (markers' sub-pixel corners; the default with --aruco-id).")
@click.option("--smoother", type=click.Choice(["rts", "butterworth", "savgol"]), default="rts", show_default=True,
              help="Smoother for speed, acceleration and jerk (rts keeps impact peaks).")
@click.option("--template", type=int, default=12, show_default=True, help="Template half-size (px).")
@click.option("--min-quality", type=float, default=0.7, show_default=True, help="Match quality below: invalid.")
@click.option("--annotate", is_flag=True, help="Also write annotated.avi: the recording with the tracked points.")
@click.option("--camera", "camera_file", type=click.Path(dir_okay=False), default=None,
              help="Lens calibration (from retarget calibrate-camera): positions are undistorted first.")
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/track", show_default=True)
def track(video, fps, points, points_file, scale_bar, homography_file, aruco_ids, aruco_dict, detect_round, tracker,
          smoother, template, min_quality, annotate, camera_file, output):
    """Track points in a (high-speed) video: positions, and with --scale-bar speed, acceleration and jerk."""
    from tqdm import tqdm

    from retarget.reports.track_report import write_track
    from retarget.tracking.calibration import scale_bar as make_scale_bar
    from retarget.tracking.calibration import to_metres
    from retarget.tracking.readers import frames, probe
    from retarget.tracking.smoothing import kinematics
    from retarget.tracking.trackers import track_points

    pts = {}
    if points_file:
        from retarget.io import read_json

        pts.update({k: tuple(map(float, v)) for k, v in read_json(points_file, "points file").items()})
    for p in points:
        if "=" not in p:
            raise RetargetError(f"--point {p!r}: write NAME=X,Y")
        name, xy = p.split("=", 1)
        pts[name] = tuple(pair(xy, f"--point {name}", 2))
    tracker = tracker or ("aruco" if aruco_ids else "template")
    if tracker == "aruco" and not aruco_ids:
        raise RetargetError("--tracker aruco needs --aruco-id ID (repeat for several)")
    if detect_round:
        from retarget.tracking.trackers import find_round_markers

        pts.update(find_round_markers(next(iter(frames(video, fps)))[2], detect_round))
        click.echo("round markers: " + ", ".join(f"{n}=({x:.1f}, {y:.1f})" for n, (x, y) in pts.items()))
    if not pts and tracker != "aruco":
        raise RetargetError("no point to track", fix="give --point NAME=X,Y, --points FILE.json, --detect-round N "
                                                     "or --aruco-id ID")
    info = probe(video, fps)
    if info.fps_source == "container":
        click.echo(f"note: using the container's frame rate {info.fps:g} fps; high-speed exports often carry the "
                   "playback rate: give the capture rate with --fps")
    with tqdm(total=info.n_frames or None, unit="frame", disable=None) as bar:
        def stream():
            for item in frames(video, fps):
                bar.update(1)
                yield item

        if tracker == "aruco":
            from retarget.tracking.trackers import track_aruco

            tr = track_aruco(stream(), list(aruco_ids), aruco_dict)
        elif tracker == "lk":
            from retarget.tracking.trackers import track_lk

            tr = track_lk(stream(), pts)
        else:
            tr = track_points(stream(), pts, template_half=template, min_quality=min_quality)
    if camera_file:
        from retarget.io import read_json
        from retarget.tracking.calibration import undistort

        tr = undistort(tr, read_json(camera_file, "camera calibration"))
    kin = None
    if scale_bar and homography_file:
        raise RetargetError("give either --scale-bar or --homography")
    if scale_bar:
        x1, y1, x2, y2, length = pair(scale_bar, "--scale-bar", 5)
        tr.calibration = make_scale_bar((x1, y1), (x2, y2), length)
    elif homography_file:
        from retarget.io import read_json
        from retarget.tracking.calibration import homography

        h = read_json(homography_file, "homography points")
        if not isinstance(h, dict) or "image_px" not in h or "world_m" not in h:
            raise RetargetError("needs image_px and world_m lists", file=homography_file)
        tr.calibration = homography(h["image_px"], h["world_m"])
    if tr.calibration:
        kin = kinematics(to_metres(tr, tr.calibration), tr.times, smoother)
    summary = write_track(tr, kin, output, inputs={"video": video} if Path(video).is_file() else {})
    if annotate:
        from retarget.reports.track_report import write_annotated

        click.echo(f"wrote {write_annotated(frames(video, fps), tr, Path(output) / 'annotated.avi')}")
    for n, bad in summary["invalid_frames"].items():
        click.echo(f"{n}: {len(tr.times) - len(bad)} of {len(tr.times)} frames valid")
    if kin:
        for n, pk in summary["kinematics"]["peak"].items():
            click.echo(f"{n}: peak speed {pk['speed_m_s']:.3f} m/s, peak acceleration {pk['acceleration_m_s2']:.1f} "
                       f"m/s² at {pk['time_of_peak_acceleration_s']:.4f} s")
    click.echo(f"wrote {output}/ (CSV per point, track.json{', speed_acceleration.png' if kin else ''})")


@cli.command("track-compare")
@click.argument("track_dir", type=click.Path(file_okay=False))
@click.option("--point", required=True, help="The tracked point to compare.")
@click.option("--fall", default="hold", show_default=True, help="The simulated fall: a sequence file, hold or limp.")
@click.option("--robot", "robot_name", default="nao", show_default=True)
@click.option("--scenario", "scenario_name", default="push-back", show_default=True, help=SCENARIO_HELP)
@click.option("--link", required=True, help="The robot link carrying the tracked point (e.g. Head).")
@click.option("--offset", default="0,0,0", show_default=True, help="The point in the link frame: X,Y,Z (m).")
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/track_compare", show_default=True)
def track_compare(track_dir, point, fall, robot_name, scenario_name, link, offset, output):
    """Compare a tracked point (from `retarget track` with a calibration) with the same body point of a
    simulated fall: speed, acceleration and jerk, aligned at impact."""
    from retarget.damage.evaluate import evaluate_named
    from retarget.io import provenance, write_json_atomic
    from retarget.reports.track_report import read_kinematics
    from retarget.robots.model import load_robot
    from retarget.sim.result import simulated_point
    from retarget.tracking.impact import compare

    path = Path(track_dir) / f"{point}.csv"
    tracked = read_kinematics(track_dir, point)
    robot = load_robot(robot_name)
    scen = make_scenario(scenario_name, None, None, None)
    sim = evaluate_named(robot, scen, load_fall(fall, robot)).result
    c = compare(tracked, simulated_point(sim, link, tuple(pair(offset, "--offset", 3))))
    c["provenance"] = provenance({"track": path}, fall=fall, robot=robot.name, scenario=scen.as_dict(), link=link)
    write_json_atomic(Path(output) / "compare.json", c)
    from retarget.reports.track_report import plot_comparison

    plot_comparison(c, Path(output) / "compare.png")
    r = c["ratios_tracked_over_simulated"]
    click.echo(f"aligned at impact (shift {c['time_shift_s'] * 1000:.1f} ms); speed RMS difference "
               f"{c['speed_rms_difference_m_s']:.3f} m/s; tracked / simulated: speed before impact "
               f"{r['speed_before_m_s']:.2f}, peak acceleration {r['peak_acceleration_m_s2']:.2f}, peak jerk "
               f"{r['peak_jerk_m_s3']:.2f}, vertical acceleration impulse {r['vertical_acceleration_impulse_m_s']:.2f}")
    click.echo(f"wrote {output}/compare.json, compare.png")


@cli.command("calibrate-camera")
@click.argument("images", type=click.Path(file_okay=False))
@click.option("--board", default="9x6", show_default=True,
              help="Checkerboard inner corners COLUMNSxROWS, or with --marker the ChArUco board's squares.")
@click.option("--square", type=float, required=True, help="Square size (m).")
@click.option("--marker", type=float, default=None, help="ChArUco: the marker size (m); the board is ChArUco.")
@click.option("--aruco-dict", default="4X4_50", show_default=True, help="ChArUco: the markers' dictionary.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="camera.json", show_default=True)
def calibrate_camera_cmd(images, board, square, marker, aruco_dict, output):
    """Lens calibration from a folder of checkerboard or ChArUco images (for retarget track --camera)."""
    from retarget.io import write_json_atomic
    from retarget.tracking.calibration import calibrate_camera, calibrate_charuco
    from retarget.tracking.readers import frames

    try:
        cols, rows = (int(v) for v in board.lower().split("x"))
    except ValueError:
        raise RetargetError(f"--board {board!r}: write COLUMNSxROWS, e.g. 9x6") from None
    imgs = [img for _, _, img in frames(images, 1.0)]
    cam = (calibrate_charuco(imgs, (cols, rows), square, marker, aruco_dict) if marker
           else calibrate_camera(imgs, (cols, rows), square))
    write_json_atomic(output, cam)
    click.echo(f"{cam['views']} views, reprojection error {cam['rms_px']:.3f} px; wrote {output}")


@cli.command("track-plot")
@click.argument("a", type=click.Path(file_okay=False))
@click.argument("b", type=click.Path(file_okay=False))
@click.option("--point", required=True, help="The tracked contact point (the same name in both tracks).")
@click.option("--labels", default="A,B", show_default=True, help="Two labels, comma-separated.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="out/two_falls.png", show_default=True)
def track_plot(a, b, point, labels, output):
    """Speed and acceleration of the contact point of two tracked falls side by side (the paper's Figs. 9-10)."""
    from retarget.reports.track_report import plot_two_falls, read_kinematics

    names = tuple((labels.split(",") + ["B"])[:2])
    click.echo(f"wrote {plot_two_falls(read_kinematics(a, point), read_kinematics(b, point), names, output)}")
