"""Reports of scored falls: the per-joint table in the layout of the paper's Tables 2-3 (Markdown, CSV), plots
in the spirit of its Figs. 5-6 (PNG), the comparison of two falls with ratios, the falls as pictures (an animation
and a body map, `retarget.reports.pictures`), and one self-contained HTML page (`retarget.reports.report_page`).
Every file is written atomically; the JSON summary records versions, parameters and inputs.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from retarget.damage.evaluate import ScoredFall
from retarget.damage.measures import MEASURES
from retarget.damage.report import DamageReport
from retarget.damage.score import load_magnitudes
from retarget.io import write_bytes_atomic, write_json_atomic, write_text_atomic
from retarget.reports import report_page
from retarget.reports.pictures import DAMAGE_CMAP, FallPictures, draw_pictures
from retarget.reports.report_page import check_spread
from retarget.reports.verdict_text import SearchOutcome, shown_falls, verdict_lines
from retarget.robots.model import LOADS, Robot
from retarget.sim.render import RenderUnavailable

LOAD_LABELS = {"axial": "axial force (N s)", "radial": "radial force (N s)",
               "rotational": "rotational torque (N m s)", "radial_torque": "radial torque (N m s)"}


def _joint_ids(robot: Robot, joints: tuple[str, ...]) -> list[str]:
    return [robot.paper_joint_id(j) for j in joints]


def table_joints(robot: Robot, falls: list[ScoredFall]) -> list[str]:
    """The tables' joint order: the objective's joints first (the paper's ID order), then the others."""
    first = falls[0].damage.objective_joints
    return list(first) + [j for j in robot.joint_names if j not in first]


def table_rows(robot: Robot, falls: list[ScoredFall]) -> tuple[list[str], list[list[str]]]:
    """Header and rows: ID, joint, then the four impulses of each fall (paper joints first, in ID order)."""
    joints = table_joints(robot, falls)
    header = ["ID", "joint"] + [f"{f.label} {k}" for f in falls for k in LOADS]
    rows = []
    for jid, j in zip(_joint_ids(robot, tuple(joints)), joints):
        row = [jid, j]
        for f in falls:
            i = f.damage.joints.index(j)
            row += [f"{v:.3f}" for v in f.damage.impulses[i]]
        rows.append(row)
    last = ["", "objective f"]
    for f in falls:
        last += [f"{f.damage.objective:.3f}" if f.damage.objective is not None else "n/a", "", "", ""]
    rows.append(last)
    return header, rows


def table_markdown(robot: Robot, falls: list[ScoredFall]) -> str:
    header, rows = table_rows(robot, falls)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def table_csv(robot: Robot, falls: list[ScoredFall]) -> str:
    header, rows = table_rows(robot, falls)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def comparison(a: DamageReport, b: DamageReport) -> dict:
    """How fall b compares with fall a: ratios a/b (> 1: b is less damaging); per measure whether it converges
    (`retarget.damage.measures.Measure.converged`: the report card compares falls only on those)."""
    def ratio(x, y):
        return float(x / y) if x is not None and y not in (None, 0) else None

    out = {"objective": {"a": a.objective, "b": b.objective, "ratio_a_over_b": ratio(a.objective, b.objective)},
           "objective_unit_free": {"a": a.objective_unit_free, "b": b.objective_unit_free,
                                   "ratio_a_over_b": ratio(a.objective_unit_free, b.objective_unit_free)},
           "impact_speed": {"a": a.impact_speed, "b": b.impact_speed,
                            "ratio_a_over_b": ratio(a.impact_speed, b.impact_speed)},
           "first_contact": {"a": a.first_contact, "b": b.first_contact},
           "valuable_parts_touched": {"a": [c.part for c in a.valuable_contacts],
                                      "b": [c.part for c in b.valuable_contacts]},
           "worst_joint": {"a": a.worst_joint, "b": b.worst_joint}, "max_impulse": {}}
    out["measures"] = {name: {"a": a.measures.get(name), "b": b.measures.get(name),
                              "ratio_a_over_b": ratio(a.measures.get(name), b.measures.get(name)),
                              "converged": m.converged}  # the report card compares the falls on it only if True
                       for name, m in MEASURES.items()}
    for k, load in enumerate(LOADS):
        out["max_impulse"][load] = {"a": float(a.impulses[:, k].max()), "b": float(b.impulses[:, k].max()),
                                    "ratio_a_over_b": ratio(a.impulses[:, k].max(), b.impulses[:, k].max())}
    return out


def nearest_joint(robot: Robot, link: str) -> str:
    """The revolute joint closest above `link` in the tree (the joint that carries its loads)."""
    parent = {j.child: j for j in robot.joints + robot.fixed_joints}
    while link in parent:
        j = parent[link]
        if j.kind == "revolute":
            return j.name
        link = j.parent
    return robot.joint_names[0]


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def plot_impulses(robot: Robot, falls: list[ScoredFall]) -> bytes:
    """Fig. 5 style: per-joint impulses of each load type, the falls side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    joints = falls[0].damage.objective_joints
    fig, axes = plt.subplots(4, 1, figsize=(11, 10), sharex=True)
    x = np.arange(len(joints))
    w = 0.8 / len(falls)
    for k, (ax, load) in enumerate(zip(axes, LOADS)):
        for n, f in enumerate(falls):
            idx = [f.damage.joints.index(j) for j in joints]
            ax.bar(x + (n - (len(falls) - 1) / 2) * w, f.damage.impulses[idx, k], w, label=f.label)
        ax.set_ylabel(LOAD_LABELS[load], fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    ids = _joint_ids(robot, joints)
    axes[-1].set_xticks(x, [f"{i} {j}" if i else j for i, j in zip(ids, joints)], rotation=70, fontsize=7)
    axes[0].legend()
    axes[0].set_title(f"{robot.name}: joint impulses after impacts")
    return _png(fig)


CONTACT_PANEL = (4.2, 2.6)  # one panel of the "around the first contact" plots, inches (at 110 dpi)
CONTACT_FONT = 10  # their text, points


def _legend_below(axes, handles_of) -> None:
    """One legend per column of `axes` (rows × columns), below the bottom row, outside the data: every label the
    column's panels carry (`handles_of(ax)` -> (handles, labels)), once."""
    for c in range(axes.shape[1]):
        found: dict[str, object] = {}
        for ax in axes[:, c]:
            for h, label in zip(*handles_of(ax)):
                found.setdefault(label, h)
        if found:
            axes[-1, c].legend(list(found.values()), list(found), loc="upper center", bbox_to_anchor=(0.5, -0.28),
                               fontsize=CONTACT_FONT, frameon=False)


def plot_contact(robot: Robot, falls: list[ScoredFall]) -> bytes:
    """Fig. 6 style, a row per fall: force and torque at the joint nearest the first contact; speed of the first
    contact point; whole-body kinetic and potential energy. Legends below the plots, outside the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(falls), 3, figsize=(3 * CONTACT_PANEL[0], CONTACT_PANEL[1] * len(falls) + 1.2),
                             squeeze=False, sharex=True)
    twins = {}
    for r, f in enumerate(falls):
        s, d = f.damage.series, f.damage
        t = f.result.times
        ax = axes[r, 0]
        if d.first_contact:
            j = nearest_joint(robot, d.first_contact)
            L = load_magnitudes(f.result, robot)[:, robot.joint_names.index(j)]
            ax.plot(t, L[:, 0], label="axial force (N)")
            ax.plot(t, L[:, 1], label="radial force (N)")
            ax.set_ylabel("force (N)", fontsize=CONTACT_FONT)
            ax2 = twins[ax] = ax.twinx()
            ax2.plot(t, L[:, 2], "k--", lw=0.8, label="rotational torque (N m, right axis)")
            ax2.plot(t, L[:, 3], "k:", lw=0.8, label="radial torque (N m, right axis)")
            ax2.set_ylabel("torque (N m)", fontsize=CONTACT_FONT)
            ax2.tick_params(labelsize=CONTACT_FONT - 1)
            ax.set_title(f"{f.label}: joint {j} (first contact {d.first_contact})", fontsize=CONTACT_FONT)
        ax = axes[r, 1]
        if "contact_speed" in s:
            ax.plot(t, s["contact_speed"], label="first contact point speed (m/s)")
            ax.set_title(f"{f.label}: first contact point", fontsize=CONTACT_FONT)
            ax.set_ylabel("speed (m/s)", fontsize=CONTACT_FONT)
        for imp in d.impacts:
            ax.axvline(imp.time, color="r", alpha=0.3, lw=0.8, label="floor impact")
        ax = axes[r, 2]
        if not s:  # a fall that was not scored (diverged, or the robot did not fall) has no series
            ax.set_title(f"{f.label}: {d.status}, not scored", fontsize=CONTACT_FONT)
            continue
        ax.plot(t, s["kinetic"], label="kinetic energy (J)")
        ax.plot(t, s["potential"] - s["potential"].min(), label="potential energy above its minimum (J)")
        ax.set_title(f"{f.label}: energy", fontsize=CONTACT_FONT)
        ax.set_ylabel("energy (J)", fontsize=CONTACT_FONT)
        for a in axes[r]:
            if f.result.start_time is not None:
                a.axvline(f.result.start_time, color="g", alpha=0.5, lw=0.8, label="reaction starts")
    for ax in axes.ravel():
        ax.tick_params(labelsize=CONTACT_FONT - 1)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)", fontsize=CONTACT_FONT)

    def handles(ax):
        h, labels = ax.get_legend_handles_labels()
        if ax in twins:
            h2, l2 = twins[ax].get_legend_handles_labels()
            h, labels = h + h2, labels + l2
        return h, labels
    _legend_below(axes, handles)
    fig.tight_layout()
    return _png(fig)


def plot_bodymap(pictures: FallPictures) -> bytes:
    """The body maps of the falls side by side on their shared colour scale (PNG; front views, the robot's right
    on the image's left)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(pictures.labels)
    fig, axes = plt.subplots(1, n, figsize=(2.3 * n + 1.4, 3.6), squeeze=False)
    for ax, label, image in zip(axes[0], pictures.labels, pictures.bodymaps):
        ax.imshow(image)
        ax.set_title(label, fontsize=10)
        ax.axis("off")
    scale = matplotlib.cm.ScalarMappable(matplotlib.colors.Normalize(0.0, pictures.damage_max or 1.0),
                                         matplotlib.colormaps[DAMAGE_CMAP])
    fig.colorbar(scale, ax=axes[0].tolist(), shrink=0.85,
                 label="joint damage β Σ$_k$ α$_k$ J$_k$ (α-weighted N s, N m s)")
    return _png(fig)


def animation_file(pictures: FallPictures) -> str:
    """The animation's file name in the report's folder: fall.mp4, or fall.gif."""
    return f"fall.{pictures.animation_kind}"


def _pictures(robot: Robot, falls: list[ScoredFall], wanted: bool) -> tuple[FallPictures | None, str | None]:
    """The falls' pictures, or None and why not."""
    if not wanted:
        return None, "pictures were not asked for"
    if not any(f.damage.status == "ok" for f in falls):
        return None, "no fall was scored"
    try:
        return draw_pictures(robot, falls), None
    except RenderUnavailable as exc:
        return None, f"no offscreen renderer on this machine ({exc})"


def write_report(robot: Robot, falls: list[ScoredFall], out: str | Path, *, provenance: dict | None = None,
                 pictures: bool = True, spread: Mapping[str, Mapping] | None = None,
                 search: SearchOutcome | None = None, notes: Sequence[str] = ()) -> dict:
    """Write table.md, table.csv, impulses.png, contact.png, damage.json, report.html into `out`, and with
    `pictures` (where a renderer works) fall.mp4 (the falls side by side; fall.gif where no video writer works)
    and bodymap.png; the page embeds every image and the video and opens with the verdict in words
    (`verdict_text.verdict_lines`, also damage.json's "verdict"). With two falls, the comparison (ratios of the
    first over the second) is included. `spread`: per fall label, the spread of its ratio to the first fall over
    an uncertainty set or repeated runs ({"min", "median", "max"}, optionally "n" the count, "valuable_safe" the
    variants in which its valuable parts are safe and "objective" whose ratio: by default the unit-free f*'s,
    `terms.SPREAD_OBJECTIVE`; `verdict_text.spread_entry` makes one of a `Spread`), shown beside that ratio.
    `search`: what a design search found (`verdict_text.SearchOutcome`): where its best is its start, the design is
    left out (the start shown once) and the verdict says so. `notes`: sentences after the verdict's (a design's
    goal, `retarget.design.goal`), in damage.json's "notes" and on the page."""
    check_spread(falls, spread)
    falls = shown_falls(falls, search)
    spread = {k: v for k, v in spread.items() if k in {f.label for f in falls}} if spread else spread
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = table_markdown(robot, falls)
    write_text_atomic(out / "table.md", md)
    write_text_atomic(out / "table.csv", table_csv(robot, falls))
    png_imp = plot_impulses(robot, falls)
    png_con = plot_contact(robot, falls)
    write_bytes_atomic(out / "impulses.png", png_imp)
    write_bytes_atomic(out / "contact.png", png_con)
    pics, missing = _pictures(robot, falls, pictures)
    bodymap = None
    if pics is not None:
        bodymap = plot_bodymap(pics)
        write_bytes_atomic(out / animation_file(pics), pics.animation)
        for stale in {"fall.mp4", "fall.gif"} - {animation_file(pics)}:  # an earlier report's other kind
            (out / stale).unlink(missing_ok=True)
        write_bytes_atomic(out / "bodymap.png", bodymap)
    summary = {"format": "retarget-damage/1", "robot": robot.name,
               "falls": [{"label": f.label, "reaction": f.result.reaction, "scenario": f.result.scenario,
                          "trigger_time_s": f.result.trigger_time, "start_time_s": f.result.start_time,
                          "simulation": f.result.meta, "damage": f.damage.as_dict()} for f in falls],
               "provenance": provenance or {},
               "pictures": ({"files": [animation_file(pics), "bodymap.png"], "falls": pics.labels} if pics is not None
                            else {"files": [], "missing": missing})}
    if search is not None:
        summary["search"] = dataclasses.asdict(search)
    summary["verdict"] = verdict_lines(falls, spread, search)
    if notes:
        summary["notes"] = list(notes)
    if len(falls) == 2:
        summary["comparison"] = comparison(falls[0].damage, falls[1].damage)
    write_json_atomic(out / "damage.json", summary)
    page = report_page.page(robot, falls, summary, joints=table_joints(robot, falls),
                            plots={"Joint impulses after the impacts": png_imp,
                                   "Around the first contact": png_con},
                            pictures=pics, bodymap_png=bodymap, missing=missing, spread=spread,
                            verdict=summary["verdict"], notes=notes)
    write_text_atomic(out / "report.html", page)
    return summary
