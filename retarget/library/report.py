"""What `retarget library evaluate` writes: evaluation.json (every case, the summary, provenance), evaluation.md
(the summary and the ratio per direction) and polar.png (left: the median ratio to no reaction per direction, the
library beside the best single fall, no reaction's 1 drawn as a circle; right: the distribution of the ratios
over every push)."""

from __future__ import annotations

import io
from pathlib import Path
from statistics import median

from retarget.io import read_json, write_bytes_atomic, write_json_atomic, write_text_atomic
from retarget.library.evaluate import Case, Evaluation, summarize

MODES = {"pick": "picking one fall", "interpolate": "interpolating between the falls around the direction"}


def _fmt(v: float | None, spec: str = ".2f") -> str:
    return "—" if v is None else format(v, spec)


def summary_lines(ev: Evaluation) -> list[str]:
    """The summary in a few lines (printed by the CLI, the head of evaluation.md)."""
    s = ev.summary
    lib, single = s["library"], s["best_single"]
    worst = s["worst_direction_deg"]
    return [f"{ev.robot}: {s['scored']} of {s['cases']} pushes scored; ratio f*(no reaction) / f* with the library: "
            f"min {_fmt(lib['min'])}, median {_fmt(lib['median'])}, max {_fmt(lib['max'])}",
            f"the library {MODES[s['other_mode']['mode']]} instead of {MODES[s['mode']]}: min "
            f"{_fmt(s['other_mode']['min'])}, "
            f"median {_fmt(s['other_mode']['median'])}, max {_fmt(s['other_mode']['max'])} ("
            + ("measures better: build with --blend" if s["other_mode_better"] and s["mode"] == "pick" else
               "measures better: build without --blend" if s["other_mode_better"] else "not better") + ")",
            f"best single fall ({ev.best_single}) played in every direction: min {_fmt(single['min'])}, median "
            f"{_fmt(single['median'])}, max {_fmt(single['max'])}",
            f"worst direction: {_fmt(worst, 'g')} deg (median ratio "
            f"{_fmt(s['per_direction_median'].get(worst) if worst is not None else None)}); a valuable part on "
            f"the floor in {s['valuable_on_floor']} of {s['cases']} pushes with the library", *_constraint_lines(s)]


def _constraint_lines(s: dict) -> list[str]:
    """The constraints-first line of a summary (none for an evaluation written before it kept the violations)."""
    c = s.get("constraints")
    if not c or not c["judged"]:
        return []
    n = c["judged"]
    return [f"constraints first, over {n} pushes: the library's fall is feasible in {c['library_feasible']} (no "
            f"reaction {c['no_reaction_feasible']}, the best single fall {c['best_single_feasible']}), feasible "
            f"wherever another tried is in {c['feasible_where_any_is']}, and ranks above no reaction in "
            f"{c['above_no_reaction']}"]


def polar_png(ev: Evaluation) -> bytes:
    """The polar plot (module doc) as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    dirs = sorted({c.direction_deg for c in ev.cases})

    def medians(f) -> list[float]:
        out = []
        for d in dirs:
            r = [x for c in ev.cases if c.direction_deg == d and (x := c.ratio(f(c))) is not None]
            out.append(float(np.median(r)) if r else np.nan)
        return out

    theta = np.radians(dirs + dirs[:1])
    fig = plt.figure(figsize=(10.5, 5.0))
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    for label, f, style in (("library", lambda c: c.f_library, "-o"),
                            (f"best single ({ev.best_single})", lambda c: c.f_single[ev.best_single], "--s")):
        m = medians(f)
        ax.plot(theta, m + m[:1], style, markersize=3, label=label)
    ax.plot(np.linspace(0, 2 * np.pi, 181), np.ones(181), "-", color="black", linewidth=0.8, label="no reaction")
    ax.set_theta_zero_location("N")  # 0 deg (falls front) up, 90 (falls left) to the left
    ax.set_title(f"{ev.robot}: median f*(no reaction) / f* per fall direction", fontsize=10)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.15), fontsize=8)
    fig.subplots_adjust(wspace=0.4)
    hist = fig.add_subplot(1, 2, 2)
    series = {"library": [c.ratio(c.f_library) for c in ev.cases],
              f"best single ({ev.best_single})": [c.ratio(c.f_single[ev.best_single]) for c in ev.cases]}
    values = [v for vs in series.values() for v in vs if v is not None]
    bins = np.linspace(0.0, max([2.0, *values]), 25)
    for label, vs in series.items():
        hist.hist([v for v in vs if v is not None], bins=bins, alpha=0.55, label=label)
    hist.axvline(1.0, color="black", linewidth=0.8)
    hist.set_xlabel("f*(no reaction) / f* per push (above 1: less damage than not reacting)")
    hist.set_ylabel("pushes")
    hist.legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def load_evaluation(path: str | Path) -> tuple[Evaluation, dict]:
    """An evaluation.json read back: the evaluation (its summary recomputed from the cases) and its provenance."""
    d = read_json(path, "evaluation file")
    cases = [Case.from_dict(c) for c in d["cases"]]
    names = list(d["summary"]["single_medians"])
    return summarize(d["robot"], cases, names, d["summary"]["mode"] == "interpolate"), d.get("provenance", {})


def write_evaluation(ev: Evaluation, folder: str | Path, provenance: dict) -> list[Path]:
    """Write evaluation.json, evaluation.md and polar.png into `folder` (atomically)."""
    folder = Path(folder)
    rows = ["| direction (deg) | picked | median ratio, library | median ratio, best single | pushes scored |",
            "|---|---|---|---|---|"]
    for d in sorted({c.direction_deg for c in ev.cases}):
        cs = [c for c in ev.cases if c.direction_deg == d]
        lib = [r for c in cs if (r := c.ratio(c.f_library)) is not None]
        one = [r for c in cs if (r := c.ratio(c.f_single[ev.best_single])) is not None]
        picked = ", ".join(sorted({c.picked for c in cs if c.picked}))
        rows.append(f"| {d:g} | {picked} | {_fmt(median(lib) if lib else None)} | "
                    f"{_fmt(median(one) if one else None)} | {len(lib)} / {len(cs)} |")
    text = "\n".join(["# Fall library evaluation", "", *summary_lines(ev), "", "![polar plot](polar.png)", "",
                      *rows, ""])
    return [write_json_atomic(folder / "evaluation.json", {**ev.as_dict(), "provenance": provenance}),
            write_text_atomic(folder / "evaluation.md", text), write_bytes_atomic(folder / "polar.png", polar_png(ev))]
