"""Episode metrics with the separation rules off, to compare with a tree from before them.

    python bench/rules_off_metrics.py OUT.json               # this tree, rules off
    python bench/rules_off_metrics.py OUT.json --as-is       # a tree without the rules (no safety keys to turn off)

Static seeds 0-2 of scripted, greedy, reference and astar_greedy: J, drops, effective drops, fuel,
completion, idle ratio and refusals. The rules off must reproduce the older tree's numbers exactly
(docs/simulator.md, 'Separation'); e.g. `git archive stage2 | tar -x -C /tmp/old`, then run this file
there with PYTHONPATH=/tmp/old and `--as-is`, and compare the two JSON files.
"""

import json
import sys

import msgspec

from firefight.evaluation.methods import make_method
from sim_node.scenario import load_scenario

KEYS = ("J", "drops", "effective_drops", "fuel_t", "mission_time_min", "idle_ratio", "refused_commands")


def main() -> int:
    out_path, as_is = sys.argv[1], "--as-is" in sys.argv[2:]
    out = {}
    for method in ("scripted", "greedy", "reference", "astar_greedy"):
        sc = load_scenario("static")
        if not as_is:
            sc = msgspec.structs.replace(sc, safety=msgspec.structs.replace(
                sc.safety, takeoffs_per_base_per_step=0, slot_spacing_km=0.0))
        for seed in range(3):
            m = make_method(method, sc).run(seed).metrics
            out[f"{method}/{seed}"] = {k: m[k] for k in KEYS}
    with open(out_path, "w") as f:
        json.dump(out, f, indent=1, sort_keys=True)
    print(f"wrote {len(out)} episodes to {out_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
