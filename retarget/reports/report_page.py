"""The report's one self-contained HTML page, read top down: the answer (the verdict in words, `verdict_text`, then
a headline card comparing the falls), the crossed thresholds per joint (collapsed), the falls as pictures (video,
filmstrips, body maps), the per-joint impulses as a heat-coloured table (collapsed), the plots, the provenance.
Every image and the video is a data URI; the page names no external resource.

Every number of the headline card sits in a cell `td[data-fall=i][data-key=k]` whose `data-value` is the number
unrounded (a text for names), for tests and scripts.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Callable, Mapping, Sequence

import matplotlib
import numpy as np

from retarget.damage.evaluate import ScoredFall
from retarget.damage.measures import MEASURES
from retarget.damage.report import Violation
from retarget.reports.pictures import DAMAGE_CMAP, FallPictures
from retarget.reports.terms import (
    CONSTRAINT_NAMES,
    HEADLINE,
    OBJECTIVE_NAMES,
    SPREAD_KEYS,
    SPREAD_OBJECTIVE,
    best_fall,
    measure_name,
    objective_text,
    objectives,
    ratio,
    symbol,
)
from retarget.robots.model import LOADS, Robot

LOAD_UNITS = {"axial": "N s", "radial": "N s", "rotational": "N m s", "radial_torque": "N m s"}
VIOLATION_WHAT = {"impulse": "{load} impulse", "impact_speed": "first impact speed",
                  "valuable_speed": "touch-down speed", "joint_range": "out of its range by"}
VIOLATION_UNITS = {"impact_speed": "m/s", "valuable_speed": "m/s", "joint_range": "rad"}
HEAT_SATURATION = 2.0  # heat-table colour saturates at this many times the threshold
NOT_COMPARED = (" Not compared between falls: not within 5 % of its 0.25 ms value at the default time step "
                "(docs/convergence.md, retarget.damage.measures.CONVERGED).")

STYLE = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:auto;padding:0 12px;color:#222}
h1{margin-bottom:4px}.sub{color:#666;margin-top:0}
.answer{font-size:1.1em;background:#f3f6fb;border-left:5px solid #2b6cb0;padding:4px 14px}.answer p{margin:6px 0}
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
#headline table{font-size:15px;width:100%}#headline th,#headline td{padding:6px 10px}
#headline td:first-child,#headline th:first-child{text-align:left;color:#444}
#headline .big td{font-size:1.6em;font-weight:600}
#headline .best{background:#eaf6ec}.badge{background:#2f855a;color:#fff;border-radius:9px;padding:1px 8px;
font-size:12px;margin-left:6px}.delta{color:#666;font-size:.85em;margin-left:6px}.bad{color:#b02a2a}
.spread{display:block;color:#666;font-size:.8em}
details{margin:8px 0}summary{cursor:pointer;font-weight:600}
.row{display:flex;gap:16px;flex-wrap:wrap;align-items:flex-start}.row>*{flex:1 1 300px}#animation{flex:1 1 100%}
#animation video,#animation img{width:100%;height:auto;background:#fff}#bodymap{flex:0 1 720px}
.plot{width:100%;height:auto}
.strip{display:flex;gap:6px;overflow-x:auto;padding-bottom:6px}
figure{margin:0}figcaption{font-size:12px;color:#444}.strip figcaption{max-width:400px}
.note{color:#666;font-size:13px}.missing{background:#fff6e5;border-left:5px solid #d69e2e;padding:8px 12px}
#joints td.hot{font-weight:700}
"""


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def _img(data: bytes, kind: str, alt: str, style: str = "max-width:100%") -> str:
    return (f'<img alt="{html.escape(alt)}" style="{style}" '
            f'src="data:image/{kind};base64,{base64.b64encode(data).decode()}">')


def _video(data: bytes, alt: str) -> str:
    """An H.264 MP4 as a looping, muted <video> with controls, its data embedded."""
    return (f'<video controls loop muted autoplay playsinline preload="auto" aria-label="{html.escape(alt)}">'
            f'<source type="video/mp4" src="data:video/mp4;base64,{base64.b64encode(data).decode()}"></video>')


def animation_html(pictures: FallPictures, alt: str) -> str:
    """The report's animation: a <video> for an MP4, an <img> for a GIF."""
    if pictures.animation_kind == "mp4":
        return _video(pictures.animation, alt)
    return _img(pictures.animation, "gif", alt)


def _cell(i: int, key: str, value: object, text: str, cls: str = "") -> str:
    value = "" if value is None else value
    c = f' class="{cls}"' if cls else ""
    return (f'<td data-fall="{i}" data-key="{html.escape(key)}" data-value="{html.escape(str(value))}"{c}>'
            f"{text}</td>")


def check_spread(falls: list[ScoredFall], spread: Mapping[str, Mapping] | None) -> None:
    """Refuse a spread for a label that is no fall's, one without finite min, median and max, one of an objective
    the fall's report does not carry, or a count of variants with the valuable parts safe ("valuable_safe") that is
    not a whole number from 0 to its "n"."""
    by_label = {f.label: f for f in falls}
    for label, s in (spread or {}).items():
        if label not in by_label:
            raise ValueError(f"spread given for {label!r}, which is not one of the falls "
                             f"({', '.join(sorted(by_label))})")
        if not all(k in s and s[k] is not None and np.isfinite(s[k]) for k in SPREAD_KEYS):
            raise ValueError(f"the spread of {label!r} needs finite {', '.join(SPREAD_KEYS)}; got {dict(s)}")
        key = s.get("objective", SPREAD_OBJECTIVE)
        if key not in objectives(by_label[label].damage):
            raise ValueError(f"the spread of {label!r} is of the objective {key!r}, which its report does not carry")
        safe, n = s.get("valuable_safe"), s.get("n")
        if safe is not None and not (n is not None and 0 <= safe <= n and float(safe).is_integer()):
            raise ValueError(f"the spread of {label!r} counts {safe} variants with its valuable parts safe, which is "
                             f"not a whole number from 0 to its n ({n})")


def _reduction(v: float | None, ref: float | None, i: int, ref_label: str) -> str:
    if i == 0:
        return '<span class="delta">reference</span>'
    if v is None or not ref:
        return ""
    return f'<span class="delta">{100 * (v / ref - 1):+.0f} % vs {html.escape(ref_label)}</span>'


def _row(name: str, falls: list[ScoredFall], best: int | None,
         cell: Callable[[int, ScoredFall], tuple[str, object, str]], *, title: str = "", cls: str = "") -> str:
    """One headline row: its name (`title` a tooltip), then per fall `cell(i, fall)` = (key, value, HTML)."""
    cells = "".join(_cell(i, *cell(i, f), "best" if i == best else "") for i, f in enumerate(falls))
    tip = f' title="{html.escape(title)}"' if title else ""
    return f'<tr class="{cls}"><td{tip}>{name}</td>{cells}</tr>'


def headline(robot: Robot, falls: list[ScoredFall], spread: Mapping[str, Mapping] | None) -> str:
    """The headline card: one column per fall, the best one marked; objectives, ratio to the first fall (with its
    spread where given), first contact, valuable parts touching, every measure with its change against the first
    fall (the change only for a measure that converges, `retarget.damage.measures.CONVERGED`: the others show their
    values alone), the count of crossed thresholds."""
    best, ref = best_fall(falls), falls[0]
    head = "".join(f'<th class="{"best" if i == best else ""}">{html.escape(f.label)}'
                   + ('<span class="badge">ranks best</span>' if i == best else "") + "</th>"
                   for i, f in enumerate(falls))
    rows = []
    for key in dict.fromkeys(k for f in falls for k in objectives(f.damage)):
        sym = html.escape(symbol(key))

        def value_cell(i, f, key=key):
            v = objectives(f.damage).get(key)
            return key, v, objective_text(key, v)

        def ratio_cell(i, f, key=key):
            r = ratio(ref.damage, f.damage, key)
            s = (spread or {}).get(f.label)
            s = s if s and s.get("objective", SPREAD_OBJECTIVE) == key else None
            extra = ('<span class="spread">spread: ' + " · ".join(f"{k} {s[k]:.3f}" for k in SPREAD_KEYS)
                     + (f" (n = {int(s['n'])})" if "n" in s else "") + "</span>") if s else ""
            return ("ratio" if key == "objective" else f"ratio:{key}"), r, ("n/a" if r is None else f"{r:.3f}") + extra
        name = OBJECTIVE_NAMES[key][0] if key in OBJECTIVE_NAMES else key.replace("_", " ")
        rows.append(_row(html.escape(name), falls, best, value_cell, cls="big" if key == HEADLINE else ""))
        rows.append(_row(f"{sym}({html.escape(ref.label)}) / {sym} (&gt; 1: less damage)", falls, best, ratio_cell,
                         cls="big" if key == HEADLINE else ""))
    def v_max(f: ScoredFall) -> float:
        """m/s: the impact-speed limit on the fall's floor (robot.json's, for the hard floor, times the floor's scale,
        `retarget.damage.feasibility.floor_limit_scale`)."""
        return robot.damage.max_impact_speed * f.damage.params.get("speed_limit_scale", 1.0)

    def contact_cell(i, f):
        d = f.damage
        if d.first_contact is None:
            return "first_contact", None, "none"
        return "first_contact", d.first_contact, (
            f'{html.escape(d.first_contact)} at <span data-key="impact_speed" data-value="{d.impact_speed}" '
            f'class="{"bad" if d.impact_speed > v_max(f) else ""}">{d.impact_speed:.2f} m/s</span>')
    rows.append(_row(f"first contact (limit {v_max(ref):.2f} m/s)", falls, best, contact_cell,
                     title="the limit is robot.json's for the hard floor, higher on a softer floor"))

    def valuable_cell(i, f):
        touched = f.damage.valuable_contacts
        return "valuable_parts", ",".join(c.part for c in touched), ", ".join(
            f'<span class="{"bad" if c.vertical_speed > c.max_vertical_speed else ""}">{html.escape(c.part)} at '
            f"{c.vertical_speed:.2f} m/s</span>" for c in touched) or "none"
    rows.append(_row("valuable parts touching the ground", falls, best, valuable_cell))
    for name in dict.fromkeys(k for f in falls for k in f.damage.measures):
        m = MEASURES.get(name)
        ref_v = ref.damage.measures.get(name)

        compared = m is not None and m.converged  # falls are compared only on a measure that converges

        def measure_cell(i, f, name=name, ref_v=ref_v, compared=compared):
            v = f.damage.measures.get(name)
            return f"measure:{name}", v, _fmt(v) + (_reduction(v, ref_v, i, ref.label) if compared else "")
        unit = f" ({html.escape(m.unit)})" if m else ""
        title = (m.description if m else "") + ("" if compared else NOT_COMPARED)
        rows.append(_row(html.escape(measure_name(name)) + unit + ("" if compared else " <small>(values only)</small>"),
                         falls, best, measure_cell, title=title.strip()))

    def violations_cell(i, f):
        d = f.damage
        if d.status != "ok":
            why = html.escape("; ".join(d.problems))
            return "violations", None, f'<span class="bad">{html.escape(d.status)}: {why}</span>'
        subjects = len({v.subject for v in d.violations})
        return "violations", len(d.violations), f"{len(d.violations)} on {subjects} joints/parts"
    rows.append(_row("thresholds and constraints crossed", falls, best, violations_cell))

    def constraints_cell(i, f):
        feas = f.damage.feasibility
        if feas is None:
            return "feasible", None, "n/a"
        broken = [k for k, ok in feas.holds.items() if not ok]
        text = "all hold" if not broken else "broken: " + ", ".join(
            f'<span class="bad">{html.escape(CONSTRAINT_NAMES[k])}</span>' for k in broken)
        return "feasible", int(feas.feasible), f"{text} (violation {feas.violation:.2f})"
    rows.append(_row("constraints (judged before damage)", falls, best, constraints_cell,
                     title="valuable parts' speed, impact speeds, joint ranges, torque on a range limit; a feasible "
                           "fall beats any infeasible one, between infeasible ones the smaller violation wins"))
    return f'<section id="headline"><table><tr><th></th>{head}</tr>{"".join(rows)}</table></section>'


def _violation_row(v: Violation) -> str:
    unit = LOAD_UNITS[v.load] if v.kind == "impulse" else VIOLATION_UNITS[v.kind]
    what = VIOLATION_WHAT[v.kind].format(load=v.load)
    return (f'<tr title="{html.escape(v.message)}"><td>{html.escape(what)}</td><td>{v.value:.3g} {unit}</td>'
            f"<td>{v.limit:.3g} {unit}</td><td>{v.value / v.limit:.2f}×</td></tr>")


def thresholds(falls: list[ScoredFall]) -> str:
    """Per fall, its crossed thresholds grouped by the joint, link or part they concern, worst first; collapsed."""
    blocks = []
    for f in falls:
        groups: dict[str, list[Violation]] = {}
        for v in f.damage.violations:
            groups.setdefault(v.subject, []).append(v)
        order = sorted(groups, key=lambda s: -max(v.value / v.limit for v in groups[s]))
        body = "".join(f'<tr><th colspan="4" style="text-align:left">{html.escape(s)} ({len(groups[s])})</th></tr>'
                       + "".join(_violation_row(v) for v in groups[s]) for s in order)
        table = (f"<table><tr><th>crossed</th><th>value</th><th>limit</th><th>× limit</th></tr>{body}</table>"
                 if groups else "<p>none</p>")
        blocks.append(f'<details class="violations"><summary>{html.escape(f.label)}: {len(f.damage.violations)} '
                      f"crossed on {len(groups)} joints/parts</summary>{table}</details>")
    return f'<section id="thresholds"><div class="row">{"".join(blocks)}</div></section>'


def pictures_section(falls: list[ScoredFall], pictures: FallPictures | None, bodymap_png: bytes | None,
                     missing: str | None) -> str:
    """The animation, the filmstrips and the body maps; or why there are none."""
    if pictures is None:
        return (f'<section id="pictures"><h2>The falls</h2><p class="missing" id="no-pictures">No pictures in this '
                f"report: {html.escape(missing or 'not drawn')}.</p></section>")
    strips = []
    for label, strip in zip(pictures.labels, pictures.strips):
        n = next(len(f.damage.impacts) for f in falls if f.label == label)
        shown = sum(len(kf.impacts) for kf, _ in strip)
        more = f" (the first {shown} of {n} impacts)" if shown < n else ""
        figs = "".join(f'<figure data-kind="{kf.kind}">{_img(jpg, "jpeg", kf.caption, "")}'
                       f"<figcaption>{html.escape(kf.caption)}</figcaption></figure>" for kf, jpg in strip)
        strips.append(f'<h3>{html.escape(label)}{more}</h3><div class="strip">{figs}</div>')
    return (f'<section id="pictures"><h2>The falls, and where they hurt</h2><div class="row">'
            f'<figure id="animation">{animation_html(pictures, "the falls side by side")}<figcaption>'
            f"The falls side by side, in step, {_speed(pictures.slowdown)}; links touching the floor (the feet "
            f"excepted) in orange.</figcaption></figure>"
            f'<figure id="bodymap">{_img(bodymap_png, "png", "body maps")}<figcaption>'
            f"Each link coloured by the largest damage β Σ<sub>k</sub> α<sub>k</sub> J<sub>k</sub> (summed over "
            f"the four loads, weighted as the objective weighs them) of the joints that carry it, one scale for "
            f"all falls; grey: links carrying no joint of the objective. Front view: the robot's right side on "
            f"the left.</figcaption></figure></div>"
            f'<h2>Filmstrips</h2><p class="note">At the trigger, at every impact (the impacting link in orange), '
            f"at rest; one camera for every fall. Pictures drawn in {pictures.seconds:.1f} s "
            f"({html.escape(pictures.backend)}).</p>{''.join(strips)}</section>")


def _speed(slowdown: float) -> str:
    return {1.0: "in real time", 2.0: "at half speed"}.get(slowdown, f"{slowdown:g} times slower than real time")


def _heat(ratio: float) -> str:
    """Background and text colour of a heat-table cell at impulse / threshold `ratio`."""
    r, g, b, _ = matplotlib.colormaps[DAMAGE_CMAP](min(ratio, HEAT_SATURATION) / HEAT_SATURATION)
    text = "#fff" if 0.299 * r + 0.587 * g + 0.114 * b < 0.5 else "#222"
    return f"background:rgb({r * 255:.0f},{g * 255:.0f},{b * 255:.0f});color:{text}"


def heat_table(robot: Robot, falls: list[ScoredFall], joints: list[str]) -> str:
    """The per-joint impulses of every fall (rows `joints`), each cell coloured by impulse / threshold."""
    thr = robot.thresholds()
    head = ("<tr><th>ID</th><th>joint</th>"
            + "".join(f'<th colspan="4" style="text-align:center">{html.escape(f.label)}</th>' for f in falls)
            + "</tr><tr><th></th><th></th>"
            + "".join(f"<th>{k.replace('_', ' ')} ({LOAD_UNITS[k]})</th>" for _ in falls for k in LOADS) + "</tr>")
    rows = []
    for j in joints:
        i = robot.index(j)
        cells = ""
        for f in falls:
            for k in range(len(LOADS)):
                v = float(f.damage.impulses[f.damage.joints.index(j), k])
                cls = ' class="hot"' if v > thr[i, k] else ""
                cells += f'<td{cls} style="{_heat(v / thr[i, k])}" title="threshold {thr[i, k]:.3g}">{v:.3f}</td>'
        rows.append(f"<tr><td>{robot.paper_joint_id(j)}</td><td>{html.escape(j)}</td>{cells}</tr>")
    return (f'<details id="joints"><summary>Per joint: the impulses of every load, coloured by impulse / threshold '
            f"(pale: far below, orange: at the threshold, dark red: {HEAT_SATURATION:g}× or more; bold: crossed)"
            f"</summary><table>{head}{''.join(rows)}</table></details>")


def verdict_html(lines: Sequence[str]) -> str:
    """The verdict's sentences (`verdict_text.verdict_lines`) as the page's opening block, one paragraph each."""
    return '<section class="answer" id="answer">' + "".join(f"<p>{html.escape(line)}</p>" for line in lines) + (
        "</section>")


def notes_html(notes: Sequence[str]) -> str:
    """Sentences after the verdict (a design's goal, `retarget.design.goal`: its parts, then the line that sums them
    up) as one collapsed block whose summary is the last sentence, so the card stays on screen; '' when none."""
    if not notes:
        return ""
    return (f'<details class="answer" id="notes"><summary>{html.escape(notes[-1])}</summary>'
            + "".join(f"<p>{html.escape(line)}</p>" for line in notes[:-1]) + "</details>")


def page(robot: Robot, falls: list[ScoredFall], summary: dict, *, joints: list[str], plots: Mapping[str, bytes],
         pictures: FallPictures | None, bodymap_png: bytes | None, missing: str | None,
         spread: Mapping[str, Mapping] | None, verdict: Sequence[str], notes: Sequence[str] = ()) -> str:
    """The whole page (module doc). `plots`: title -> PNG, shown after the table; `missing`: why there are no
    pictures (when `pictures` is None); `verdict`: the sentences that open it (`verdict_text.verdict_lines`);
    `notes`: sentences after it, collapsed (`notes_html`)."""
    scen = falls[0].result.scenario.get("name", "")
    plot_html = "".join(f"<h2>{html.escape(title)}</h2>{_img(png, 'png', title, 'max-width:100%')}"
                        for title, png in plots.items())
    prov = html.escape(json.dumps(summary.get("provenance", {}), indent=1, default=str))
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>Damage report: {html.escape(robot.name)}</title>"
            f"<style>{STYLE}</style></head><body><h1>Damage report: {html.escape(robot.name)}</h1>"
            f'<p class="sub">{html.escape(str(scen))}; {len(falls)} falls compared, the first the reference</p>'
            f"{verdict_html(verdict)}{notes_html(notes)}{headline(robot, falls, spread)}"
            f"<h2>Thresholds crossed</h2>{thresholds(falls)}"
            f"{pictures_section(falls, pictures, bodymap_png, missing)}"
            f"<h2>Per joint</h2>{heat_table(robot, falls, joints)}{plot_html}"
            f"<details><summary>Provenance</summary><pre>{prov}</pre></details></body></html>\n")
