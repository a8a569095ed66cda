"""The `retarget` command line.

Every expected error (`RetargetError`) is printed as one readable message, exit status 2, without a
traceback; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from retarget import __version__
from retarget.errors import RetargetError


class _Group(click.Group):
    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except RetargetError as exc:
            click.echo(f"error: {exc.render()}", err=True)
            sys.exit(2)
        except KeyboardInterrupt:
            click.echo("interrupted: the files already written are kept (optimize resumes from its checkpoint "
                       "when run again with the same options)", err=True)
            sys.exit(130)


@click.group(cls=_Group)
@click.version_option(__version__, prog_name="retarget")
def cli() -> None:
    """Turn human fall motion capture into low-damage robot fall sequences."""


@cli.command()
@click.argument("robots", nargs=-1)
@click.option("--joints/--no-joints", default=True, help="List each robot's joints and limits.")
def robots(robots: tuple[str, ...], joints: bool) -> None:
    """List the available robots (or the named ones / robot folders) with joints, mass and height."""
    from retarget.kinematics import robot_height
    from retarget.robot import available_robots, load_robot

    for name in robots or available_robots():
        r = load_robot(name)
        click.echo(f"{r.name}: {r.description}")
        click.echo(f"  folder {r.folder}")
        click.echo(f"  {r.n} joints ({len(r.actuated)} motors), mass {r.mass:.3f} kg, height {robot_height(r):.3f} m")
        for follower, leader in r.couplings:
            click.echo(f"  {follower} is driven by {leader} (one motor)")
        click.echo("  frames: " + ", ".join(f"{k}={v}" for k, v in r.frames.items()))
        click.echo("  valuable parts: " + ", ".join(f"{p.name} ({p.what})" for p in r.valuable_parts))
        if joints:
            click.echo(f"  {'joint':<28}{'min deg':>9}{'max deg':>9}{'N m':>8}{'rad/s':>8}")
            for j in r.joints:
                click.echo(f"  {j.name:<28}{j.lower * 57.29578:>9.2f}{j.upper * 57.29578:>9.2f}"
                           f"{j.effort:>8.3f}{j.velocity:>8.3f}")


def _print_falls(falls) -> None:
    click.echo(f"{len(falls)} fall(s) found:")
    for f in falls:
        click.echo(f"  [{f.index}] {f.onset_s:7.2f} s → impact {f.impact_s:7.2f} s ({f.first_contact}), rest "
                   f"{f.end_s:7.2f} s; pelvis drop {f.drop_m:.2f} m, peak descent {f.peak_descent_speed:.2f} m/s")


def quality_summary(seq) -> str:
    """The retargeting quality report in a few lines."""
    d = seq.diagnostics
    err = d["keypoint_error_m"]
    speed = d["peak_speed_over_limit"]
    fast = max(speed, key=speed.get)
    lines = [
        f"{len(seq.times)} frames, {seq.duration:.3f} s on the robot "
        f"(time scale {seq.provenance['parameters']['time_scale']:.3f}), {len(seq.keyframes)} keyframes",
        f"keypoint error after scaling: mean {err['mean'] * 1000:.1f} mm, worst {err['worst'] * 1000:.1f} mm "
        f"({max(err['worst_by_frame'], key=err['worst_by_frame'].get)})",
        f"joint-limit violations: {d['joint_limit_violations']}; smallest margin "
        f"{min(d['joint_limit_margin_min_rad'].values()):.4f} rad",
        f"peak joint speed: {speed[fast]:.2f} × limit ({fast}); speed-limit violations: {d['speed_limit_violations']}",
        f"floor: robot lifted by up to {d['floor_lift_max_m'] * 1000:.1f} mm in {d['floor_lift_frames']} frames; "
        f"lowest point {d['lowest_point_after_lift_m'] * 1000:.1f} mm",
    ]
    sc = d.get("self_collisions", [])
    lines.append("self-collisions: none" if not sc else "self-collisions: " + ", ".join(
        f"{a}–{b} ({n} frames)" for (a, b), n in ((c["bodies"], c["frames"]) for c in sc)))
    return "\n".join(lines)


@cli.command()
@click.argument("source", type=click.Path())
@click.option("--robot", "robot_name", default="nao", show_default=True, help="Robot name or robot folder.")
@click.option("--fall", "fall_index", type=int, default=None, help="Index of the fall to use (default: the first).")
@click.option("--start", type=float, default=None, help="Start of the range to retarget (s), instead of --fall.")
@click.option("--end", type=float, default=None, help="End of the range to retarget (s).")
@click.option("--backend", type=click.Choice(["placo", "pink"]), default="placo", show_default=True)
@click.option("--time-scale", type=float, default=None, help="Robot time / human time (default sqrt(L_robot/L_human)).")
@click.option("--units", default="auto", show_default=True, help="BVH units: auto, m, cm, mm, inch, cmu.")
@click.option("--up", default="auto", show_default=True, help="BVH up axis: auto, x, y, z, -x, -y, -z.")
@click.option("--mapping", type=click.Path(dir_okay=False), default=None, help="Skeleton mapping file (JSON).")
@click.option("--keyframes", type=int, default=None, help="Keep this many keyframes (default: error bound).")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False), default=None, help="Also export a CSV table.")
@click.option("--naoqi", "naoqi_path", type=click.Path(dir_okay=False), default=None,
              help="Also export a NAOqi angleInterpolation timeline (JSON).")
@click.option("--list", "list_only", is_flag=True, help="Only list the falls found.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="fall.json", show_default=True)
def seed(source, robot_name, fall_index, start, end, backend, time_scale, units, up, mapping, keyframes,
         csv_path, naoqi_path, list_only, output):
    """Retarget a human fall onto a robot: a fall sequence file. SOURCE is a BVH file, a .motion.json human
    motion, or the folder of a side-view video tracked by `retarget track` (points head, shoulder, elbow, wrist,
    hip, knee, ankle, toe; calibrated with --scale-bar)."""
    from tqdm import tqdm

    from retarget.falls import choose_fall, find_falls
    from retarget.motion import load_motion
    from retarget.retarget import retarget
    from retarget.robot import load_robot
    from retarget.sequence import export_sequence, extract_keyframes, save_sequence

    if Path(source).is_dir():
        from retarget.tracking import motion_from_track, read_track_dir

        track_, metres = read_track_dir(source)
        motion = motion_from_track(track_, metres, source=str(source))
    else:
        motion = load_motion(source, units=units, up=up, mapping=mapping)
    src = motion.source
    click.echo(f"{source}: {motion.n_frames} frames at {1 / motion.frame_time:.1f} fps, units {src.get('units')}, "
               f"up {src.get('up_axis')}, skeleton {src.get('skeleton_height_m', 0):.2f} m")
    falls = find_falls(motion)
    _print_falls(falls)
    if list_only:
        return
    first, last = choose_fall(motion, falls, index=fall_index, start=start, end=end)
    robot = load_robot(robot_name)
    click.echo(f"retargeting frames {first}..{last - 1} onto {robot.name} with {backend}")
    with tqdm(total=last - first, unit="frame", disable=None) as bar:
        seq = retarget(motion, robot, first, last, backend=backend, time_scale=time_scale, progress=bar.update)
    if keyframes is not None:
        from dataclasses import replace

        seq = replace(seq, keyframes=extract_keyframes(seq, count=keyframes))
    save_sequence(seq, output)
    click.echo(quality_summary(seq))
    click.echo(f"wrote {output}")
    if csv_path:
        click.echo(f"wrote {export_sequence(seq, csv_path)}")
    if naoqi_path:
        click.echo(f"wrote {export_sequence(seq, naoqi_path)}")


SCENARIO_HELP = ("push-back (pushed from the front, falls backwards), push-front, push-left, push-right, "
                 "or intentional (the sequence starts at t = 0)")


def _scenario_options(f):
    f = click.option("--scenario", "scenario_name", default="push-back", show_default=True, help=SCENARIO_HELP)(f)
    f = click.option("--push-speed", type=float, default=None,
                     help="Push strength as the whole-body speed it would give (m/s); default 1.0.")(f)
    f = click.option("--timestep", type=float, default=None, help="Simulation timestep (s), at most 0.002.")(f)
    return click.option("--friction", type=float, default=None, help="Floor friction coefficient; default 1.0.")(f)


def _make_scenario(name: str, push_speed, timestep, friction):
    from retarget.scenario import scenario

    kw = {k: v for k, v in (("speed", push_speed), ("timestep", timestep), ("friction", friction)) if v is not None}
    return scenario(name, **kw)


def _load_fall(arg: str, robot):
    """A sequence file, or a baseline name (hold, limp)."""
    from retarget.evaluate import BASELINES
    from retarget.sequence import load_sequence

    if arg in BASELINES:
        return arg
    seq = load_sequence(arg)
    if seq.robot != robot.name:
        from retarget.errors import RetargetError

        raise RetargetError(f"the sequence is for robot {seq.robot!r}, not {robot.name!r}", file=arg,
                            fix=f"pass --robot {seq.robot} or retarget the fall onto {robot.name}")
    return seq


def _report(robot, falls, out, prov) -> None:
    from retarget.errors import RetargetError
    from retarget.report import write_report

    summary = write_report(robot, falls, out, provenance=prov)
    for f in falls:
        d = f.damage
        if d.status == "ok":
            touched = ", ".join(c["part"] for c in d.valuable_contacts) or "none"
            click.echo(f"{f.label:>14}: f = {d.objective:9.3f}; first contact {d.first_contact} at "
                       f"{d.impact_speed:.2f} m/s; valuable parts on the ground: {touched}; "
                       f"{len(d.violations)} threshold/constraint flags")
        else:
            click.echo(f"{f.label:>14}: {d.status}: {'; '.join(d.violations)}")
    if "comparison" in summary and summary["comparison"]["objective"]["ratio_a_over_b"] is not None:
        click.echo(f"ratio f({falls[0].label}) / f({falls[1].label}) = "
                   f"{summary['comparison']['objective']['ratio_a_over_b']:.3f}")
    click.echo(f"report written to {out}/report.html (tables, plots, damage.json)")
    bad = [f for f in falls if f.damage.status == "diverged"]
    if bad:
        raise RetargetError(f"the simulation of {bad[0].label!r} diverged and was not scored: "
                            + "; ".join(bad[0].damage.violations),
                            fix="check the sequence (joint speeds, targets) or use a smaller --timestep")


@cli.command()
@click.argument("fall", type=click.Path(dir_okay=False))
@click.option("--robot", "robot_name", default=None, help="Robot name or folder (default: the sequence's robot).")
@_scenario_options
@click.option("--baseline", type=click.Choice(["hold", "limp", "none"]), default="hold", show_default=True,
              help="Compare with no reaction (hold), servos off (limp), or nothing.")
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/score", show_default=True)
def score(fall, robot_name, scenario_name, push_speed, timestep, friction, baseline, output):
    """Simulate a fall sequence in a scenario and score its damage (report with tables and plots)."""
    from retarget.evaluate import evaluate_named
    from retarget.io import provenance
    from retarget.robot import load_robot
    from retarget.sequence import load_sequence

    robot = load_robot(robot_name or load_sequence(fall).robot)
    scen = _make_scenario(scenario_name, push_speed, timestep, friction)
    falls = [evaluate_named(robot, scen, _load_fall(fall, robot), "sequence")]
    if baseline != "none":
        falls.insert(0, evaluate_named(robot, scen, baseline))
    _report(robot, falls, output, provenance({"fall": fall}, scenario=scen.as_dict(), baseline=baseline))


@cli.command()
@click.argument("a")
@click.argument("b")
@click.option("--robot", "robot_name", default="nao", show_default=True)
@_scenario_options
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/compare", show_default=True)
def compare(a, b, robot_name, scenario_name, push_speed, timestep, friction, output):
    """Compare two falls (sequence files, or the baselines hold / limp) side by side, with ratios."""
    from pathlib import Path

    from retarget.evaluate import evaluate_named
    from retarget.io import provenance
    from retarget.robot import load_robot

    robot = load_robot(robot_name)
    scen = _make_scenario(scenario_name, push_speed, timestep, friction)
    falls = [evaluate_named(robot, scen, _load_fall(x, robot), Path(x).stem) for x in (a, b)]
    inputs = {k: v for k, v in (("a", a), ("b", b)) if Path(v).is_file()}
    _report(robot, falls, output, provenance(inputs, scenario=scen.as_dict()))


@cli.command()
@click.option("--robot", "robot_name", default="nao", show_default=True)
@click.option("--clip", default=None, help="A shipped clip (mocap_data/) or a BVH file; default: the CMU fall.")
@click.option("--scenario", "scenario_name", default="push-front", show_default=True, help=SCENARIO_HELP)
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/demo", show_default=True)
def demo(robot_name, clip, scenario_name, output):
    """The main job: a shipped human fall retargeted onto the robot, simulated after a push, scored against
    no reaction, report written."""
    from pathlib import Path

    from retarget.data import DEFAULT_CLIP, shipped_clip
    from retarget.evaluate import evaluate_named
    from retarget.falls import choose_fall, find_falls
    from retarget.io import provenance
    from retarget.motion import load_motion
    from retarget.retarget import retarget
    from retarget.robot import load_robot
    from retarget.scenario import scenario
    from retarget.sequence import save_sequence

    path = Path(clip) if clip and Path(clip).is_file() else shipped_clip(clip or DEFAULT_CLIP)
    robot = load_robot(robot_name)
    motion = load_motion(path)
    falls = find_falls(motion)
    _print_falls(falls)
    first, last = choose_fall(motion, falls)
    seq = retarget(motion, robot, first, last)
    click.echo(quality_summary(seq))
    save_sequence(seq, Path(output) / "fall.json")
    scen = scenario(scenario_name)
    click.echo(f"simulating {scenario_name} on {robot.name}: no reaction, then the retargeted fall")
    result = [evaluate_named(robot, scen, "hold"), evaluate_named(robot, scen, seq, "retargeted")]
    _report(robot, result, output, provenance({"clip": path}, scenario=scen.as_dict()))


@cli.command()
@click.argument("fall", type=click.Path(dir_okay=False))
@click.option("--robot", "robot_name", default=None, help="Robot name or folder (default: the sequence's robot).")
@click.option("--scenario", "scenario_names", multiple=True, default=["push-back"], show_default=True,
              help="Scenario to design for; repeat for several (" + SCENARIO_HELP + ").")
@click.option("--push-speed", "push_speeds", type=float, multiple=True,
              help="Push strength(s) (m/s); repeat for several. Every scenario is combined with every speed.")
@click.option("--friction", "frictions", type=float, multiple=True, help="Floor friction(s); repeat for several.")
@click.option("--aggregate", type=click.Choice(["mean", "max"]), default="mean", show_default=True,
              help="Average or worst case over the scenarios.")
@click.option("--budget", type=int, default=3000, show_default=True, help="Candidate evaluations.")
@click.option("--keyframes", type=int, default=6, show_default=True, help="Keyframes in the design.")
@click.option("--seed", type=int, default=1, show_default=True, help="Random seed (same seed, same result).")
@click.option("--resume/--no-resume", default=True, show_default=True, help="Resume from out/checkpoint.pkl.")
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/optimize", show_default=True)
def optimize(fall, robot_name, scenario_names, push_speeds, frictions, aggregate, budget, keyframes, seed, resume,
             output):
    """Design a better fall: CMA-ES over the keyframes of FALL, minimising the paper's objective with penalties."""
    from tqdm import tqdm

    from retarget.design import optimize as run
    from retarget.evaluate import evaluate_named
    from retarget.robot import load_robot
    from retarget.scenario import scenario
    from retarget.sequence import load_sequence

    seq = load_sequence(fall)
    robot = load_robot(robot_name or seq.robot)
    scens = [scenario(n, **{k: v for k, v in (("speed", sp), ("friction", fr)) if v is not None})
             for n in scenario_names for sp in (push_speeds or [None]) for fr in (frictions or [None])]
    click.echo(f"designing on {robot.name} over {len(scens)} scenario(s), budget {budget} evaluations, seed {seed}")
    with tqdm(total=budget, unit="eval", disable=None) as bar:
        def progress(n, best):
            bar.update(n)
            bar.set_postfix(best=f"{best:.3f}")

        res = run(robot, seq, scens, output, budget=budget, seed=seed, n_keyframes=keyframes, aggregate=aggregate,
                  resume=resume, progress=progress)
    click.echo(f"cost: seed {res.seed_cost:.3f} → best {res.best_cost:.3f} after {res.evaluations} evaluations")
    falls = [evaluate_named(robot, scens[0], "hold"), evaluate_named(robot, scens[0], seq, "seed"),
             evaluate_named(robot, scens[0], res.best, "designed")]
    for f in falls:
        d = f.damage
        touched = ", ".join(c["part"] for c in d.valuable_contacts) or "none"
        click.echo(f"{f.label:>12} in {scens[0].name}: f = {d.objective:.3f}, first contact {d.first_contact}, "
                   f"valuable parts on the ground: {touched}")
    from retarget.report import write_report

    write_report(robot, [falls[0], falls[2]], Path(output) / "report")
    click.echo(f"wrote {output}/best.json, history.jsonl, optimize.json, report/report.html")


def _pair(text: str, what: str, n: int) -> list[float]:
    from retarget.errors import RetargetError

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != n:
        raise RetargetError(f"{what}: expected {n} comma-separated numbers, got {text!r}")
    return vals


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

    from retarget.errors import RetargetError
    from retarget.smoothing import kinematics
    from retarget.track_report import write_track
    from retarget.tracking import scale_bar as make_scale_bar
    from retarget.tracking import to_metres, track_points
    from retarget.video import frames, probe

    pts = {}
    if points_file:
        from retarget.io import read_json

        pts.update({k: tuple(map(float, v)) for k, v in read_json(points_file, "points file").items()})
    for p in points:
        if "=" not in p:
            raise RetargetError(f"--point {p!r}: write NAME=X,Y")
        name, xy = p.split("=", 1)
        pts[name] = tuple(_pair(xy, f"--point {name}", 2))
    tracker = tracker or ("aruco" if aruco_ids else "template")
    if tracker == "aruco" and not aruco_ids:
        raise RetargetError("--tracker aruco needs --aruco-id ID (repeat for several)")
    if detect_round:
        from retarget.tracking import find_round_markers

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
            from retarget.tracking import track_aruco

            tr = track_aruco(stream(), list(aruco_ids), aruco_dict)
        elif tracker == "lk":
            from retarget.tracking import track_lk

            tr = track_lk(stream(), pts)
        else:
            tr = track_points(stream(), pts, template_half=template, min_quality=min_quality)
    if camera_file:
        from retarget.io import read_json
        from retarget.tracking import undistort

        tr = undistort(tr, read_json(camera_file, "camera calibration"))
    kin = None
    if scale_bar and homography_file:
        raise RetargetError("give either --scale-bar or --homography")
    if scale_bar:
        x1, y1, x2, y2, length = _pair(scale_bar, "--scale-bar", 5)
        tr.calibration = make_scale_bar((x1, y1), (x2, y2), length)
    elif homography_file:
        from retarget.io import read_json
        from retarget.tracking import homography

        h = read_json(homography_file, "homography points")
        if not isinstance(h, dict) or "image_px" not in h or "world_m" not in h:
            raise RetargetError("needs image_px and world_m lists", file=homography_file)
        tr.calibration = homography(h["image_px"], h["world_m"])
    if tr.calibration:
        kin = kinematics(to_metres(tr, tr.calibration), tr.times, smoother)
    summary = write_track(tr, kin, output, inputs={"video": video} if Path(video).is_file() else {})
    if annotate:
        from retarget.track_report import write_annotated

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
    from retarget.evaluate import evaluate_named
    from retarget.io import provenance, write_json_atomic
    from retarget.robot import load_robot
    from retarget.track_report import read_kinematics
    from retarget.validate import compare, simulated_point

    path = Path(track_dir) / f"{point}.csv"
    tracked = read_kinematics(track_dir, point)
    robot = load_robot(robot_name)
    scen = _make_scenario(scenario_name, None, None, None)
    sim = evaluate_named(robot, scen, _load_fall(fall, robot)).result
    c = compare(tracked, simulated_point(sim, link, tuple(_pair(offset, "--offset", 3))))
    c["provenance"] = provenance({"track": path}, fall=fall, robot=robot.name, scenario=scen.as_dict(), link=link)
    write_json_atomic(Path(output) / "compare.json", c)
    from retarget.track_report import plot_comparison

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
    from retarget.errors import RetargetError
    from retarget.io import write_json_atomic
    from retarget.tracking import calibrate_camera, calibrate_charuco
    from retarget.video import frames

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
    from retarget.track_report import plot_two_falls, read_kinematics

    names = tuple((labels.split(",") + ["B"])[:2])
    click.echo(f"wrote {plot_two_falls(read_kinematics(a, point), read_kinematics(b, point), names, output)}")


@cli.command()
@click.argument("fall", type=click.Path(dir_okay=False))
@click.option("--robot", "robot_name", default=None,
              help="Robot name or folder (default: the sequence's robot; nao for a BVH file).")
@_scenario_options
@click.option("--port", type=int, default=8765, show_default=True, help="Local port (0: any free port).")
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/design", show_default=True,
              help="Folder for saved sequences, exports and optimizer runs.")
def design(fall, robot_name, scenario_name, push_speed, timestep, friction, port, output):
    """The interactive fall designer: a local web app (127.0.0.1 only, works offline) to edit the keyframes of
    FALL (a sequence file, or a BVH file whose first fall is retargeted), run the fall and see its damage.
    It answers only its own page: open the address it prints, whose ?token= is new each time."""
    from retarget import designer
    from retarget.robot import load_robot
    from retarget.sequence import load_sequence
    from retarget.webapp import make_server

    if Path(fall).suffix.lower() == ".bvh":
        from retarget.retarget import retarget_file

        robot = load_robot(robot_name or "nao")
        click.echo(f"retargeting the first fall of {fall} onto {robot.name} ...")
        seq = retarget_file(fall, robot)
    else:
        seq = load_sequence(fall)
        robot = load_robot(robot_name or seq.robot)
    session = designer.new_session(robot, seq, _make_scenario(scenario_name, push_speed, timestep, friction), output)
    try:
        server = make_server(session, port)
    except OSError as exc:
        from retarget.errors import RetargetError

        raise RetargetError(f"cannot listen on 127.0.0.1:{port}: {exc.strerror}",
                            fix="pass another --port (or --port 0 for any free one)") from None
    click.echo(f"fall designer for {robot.name}: open {server.url} (Ctrl-C stops it; the address holds this "
               f"session's token); files go to {Path(output).resolve()}")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        click.echo("stopped")
    finally:
        server.server_close()


def main() -> None:
    """Console entry point."""
    cli()


if __name__ == "__main__":
    main()
