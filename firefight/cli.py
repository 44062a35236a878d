"""`firefight`: the command line. Subcommands call the simulator and methods; nothing imports this."""

from __future__ import annotations

import argparse
import json
import sys
import time

from sim_node.scenario import SUITES, ScenarioError, load_scenario


def _methods() -> dict:
    from baselines.reference import ReferencePolicy
    return {"reference": ReferencePolicy}


def _print_metrics(m: dict) -> None:
    width = max(len(k) for k in m)
    for k, v in m.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        print(f"  {k:<{width}}  {v}")


def cmd_sim(args) -> int:
    scenario = load_scenario(path=args.scenario) if args.scenario else load_scenario(args.suite)
    methods = _methods()
    if args.method not in methods:
        print(f"firefight sim: unknown method {args.method!r}; known: {', '.join(methods)}", file=sys.stderr)
        return 2
    from sim_node.episode import run_episode
    policy = methods[args.method]()
    steps = [int(s) for s in args.render_steps.split(",")] if args.render_steps else []
    t0 = time.perf_counter()
    result = run_episode(scenario, args.seed, policy, trace=args.trace, record=bool(args.render))
    wall = time.perf_counter() - t0
    m = result.metrics
    print(f"firefight sim: suite {scenario.name}, seed {args.seed}, method {args.method} "
          f"({policy.flight_mode} flight), {m['steps']} steps in {wall:.2f} s")
    _print_metrics(m)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(m, f, indent=2)
        print(f"wrote {args.json}")
    if args.render:
        from sim_node.render import render_episode
        for path in render_episode(result, args.render, steps):
            print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="firefight", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("sim", help="run one seeded episode and print its metrics")
    p.add_argument("--suite", choices=SUITES, default="static")
    p.add_argument("--scenario", metavar="FILE", help="your own scenario YAML (may `extends:` a suite)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--method", default="reference")
    p.add_argument("--json", metavar="FILE", help="write the metrics as JSON")
    p.add_argument("--trace", metavar="FILE", help="write the per-step trajectory as JSON lines")
    p.add_argument("--render", metavar="PNG", help="draw the map at the end (and at --render-steps)")
    p.add_argument("--render-steps", metavar="T1,T2", help="also draw the map after these steps")
    p.set_defaults(func=cmd_sim)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as e:
        print(f"firefight: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
