"""Check a fall against the design goal: (a) feasible wherever a baseline is, (b) no worse than the best baseline
(no reaction, limp, B-Human's FallEngine, NAOqi's fall manager) on every measure, (c) at most half its damage at the
median, over the uncertainty set (`retarget.goal_check`; `retarget optimize` prints the same after its verdict). Here
the NAO's crouch strategy pushed from behind, over the nominal fall and three variants to keep it short.

    python examples/design_goal.py [FALL.json]
"""

import sys

from retarget import goal_check, load_robot, load_sequence, scenario, strategy_seeds, uncertainty_set

nao = load_robot("nao")
scen = scenario("push-front")
fall = load_sequence(sys.argv[1]) if len(sys.argv) > 1 else strategy_seeds(nao, "front")["crouch"]
variants = uncertainty_set(scen)[:4]  # the nominal fall first; drop [:4] for the whole set
record = goal_check(nao, scen, fall, variants=variants)
print("\n".join(record["lines"]))
print("met:", {part: record["met"][part] for part in ("a", "b", "c")})
