"""`retarget design`: the interactive fall designer (a local web app)."""

from __future__ import annotations

from pathlib import Path

import click

from retarget.cli.common import check_sequence, make_scenario, scenario_options, sequence_robot, with_warnings
from retarget.cli.group import cli


@cli.command()
@click.argument("fall", type=click.Path(dir_okay=False))
@click.option("--robot", "robot_name", default=None,
              help="Robot name or folder (default: the sequence's robot; nao for a BVH file).")
@scenario_options
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="Local port (0: any free port).")
@click.option("-o", "--output", type=click.Path(file_okay=False), default="out/design", show_default=True,
              help="Folder for saved sequences, exports and optimizer runs.")
def design(fall, robot_name, scenario_name, push_speed, timestep, after, floor, friction, port, output):
    """The interactive fall designer: a local web app (127.0.0.1 only, works offline) to edit the keyframes of
    FALL (a sequence file, or a BVH file whose first fall is retargeted), run the fall and see its damage.
    It answers only its own page: open the address it prints, whose ?token= is new each time."""
    from retarget.design import session as designer
    from retarget.design.webapp import make_server
    from retarget.retargeting.sequence import load_sequence
    from retarget.robots.model import load_robot

    scen = make_scenario(scenario_name, push_speed, timestep, friction, floor, after)
    if Path(fall).suffix.lower() == ".bvh":
        from retarget.retargeting.pipeline import retarget_file

        robot = load_robot(robot_name or "nao")
        click.echo(f"retargeting the first fall of {fall} onto {robot.name} ...")
        seq = retarget_file(fall, robot)
    else:
        robot = sequence_robot(fall, robot_name)
        seq = load_sequence(fall)
    check_sequence(seq, robot, scen, fall)
    session = designer.new_session(robot, with_warnings(seq), scen, output)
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
