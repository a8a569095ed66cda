"""The `retarget` command line.

Every expected error (`RetargetError`) is printed as one readable message, exit status 2, without a
traceback; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import sys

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
@click.argument("source", type=click.Path(dir_okay=False))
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
    """Retarget a human fall (BVH, or a tracked video's .motion.json) onto a robot: a fall sequence file."""
    from tqdm import tqdm

    from retarget.falls import choose_fall, find_falls
    from retarget.motion import load_motion
    from retarget.retarget import retarget
    from retarget.robot import load_robot
    from retarget.sequence import export_sequence, extract_keyframes, save_sequence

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


def main() -> None:
    """Console entry point."""
    cli()


if __name__ == "__main__":
    main()
