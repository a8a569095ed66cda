"""`retarget seed`: a human fall retargeted onto a robot."""

from __future__ import annotations

from pathlib import Path

import click

from retarget.cli.common import print_falls, quality_summary
from retarget.cli.group import cli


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

    from retarget.mocap.falls import choose_fall, find_falls
    from retarget.mocap.motion import load_motion
    from retarget.retargeting.pipeline import retarget
    from retarget.retargeting.sequence import export_sequence, extract_keyframes, save_sequence
    from retarget.robots.model import load_robot

    if Path(source).is_dir():
        from retarget.tracking.human import motion_from_track
        from retarget.tracking.track import read_track_dir

        track_, metres = read_track_dir(source)
        motion = motion_from_track(track_, metres, source=str(source))
    else:
        motion = load_motion(source, units=units, up=up, mapping=mapping)
    src = motion.source
    click.echo(f"{source}: {motion.n_frames} frames at {1 / motion.frame_time:.1f} fps, units {src.get('units')}, "
               f"up {src.get('up_axis')}, skeleton {src.get('skeleton_height_m', 0):.2f} m")
    falls = find_falls(motion)
    print_falls(falls)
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
