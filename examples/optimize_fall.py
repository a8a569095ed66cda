"""Design a fall for the H1 pushed from behind (falling forwards) from the strategy seeds, with the search's
portfolio (every joint's angle from the best start, the strategy basis from the next), then the same search without
the valuable-part goal: the goal's price is the ratio of the two designs' f*. A small budget keeps it short; the
command line does the same with `retarget optimize --robot h1 --scenario push-front [--no-valuable-goal]`.

    python examples/optimize_fall.py [BUDGET]
"""

import sys
from pathlib import Path

from retarget.damage.evaluate import evaluate_named
from retarget.design.search import (
    DEFAULT_PENALTIES,
    DEFAULT_SEARCH_PARAMETERIZATION,
    NO_VALUABLE_GOAL,
    design_fall,
    run_parameterizations,
)
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario

budget = int(sys.argv[1]) if len(sys.argv) > 1 else 40
h1 = load_robot("h1")
scen = scenario("push-front")
no_reaction = evaluate_named(h1, scen, "hold").damage.objective_unit_free
designs = {}
for label, penalties in (("with the goal", DEFAULT_PENALTIES), ("without the goal", NO_VALUABLE_GOAL)):
    out = Path("out/example_optimize") / label.replace(" ", "_")
    res = design_fall(h1, scen, out, budget=budget, penalties=penalties, resume=False)
    d = evaluate_named(h1, scen, res.best).damage
    designs[label] = d.objective_unit_free
    kinds = run_parameterizations(DEFAULT_SEARCH_PARAMETERIZATION, len(res.runs))
    runs = ", ".join(f"{name} over {kind}" for name, kind in zip(res.runs, kinds))
    print(f"{label}: winner {res.winner} ({'refined' if res.refined else 'as is'}; runs: {runs}); f* "
          f"{d.objective_unit_free:.4f} against no reaction's {no_reaction:.4f} (ratio "
          f"{no_reaction / d.objective_unit_free:.2f}); on the floor: "
          f"{', '.join(c.part for c in d.valuable_contacts) or 'no valuable part'}; wrote {out}/best.json")
price = designs["with the goal"] / designs["without the goal"] - 1.0
print(f"the valuable-part goal's price in f*: {100 * price:+.0f} % at a budget of {budget} (the case study's, at 300: "
      "docs/case_study/summary.md)")
