"""`firefight`: the command line. Subcommands call the simulator, the method registry
(`firefight/evaluation/methods.py`) and the evaluation; no package imports this one."""

from __future__ import annotations

import argparse
import json
import sys
import time

from firefight.evaluation.methods import known_methods
from firefight.levels.config import LevelsError
from sim_node.scenario import SUITES, ScenarioError, load_scenario


def _seed(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a non-negative integer, got {value}")
    return value


def _steps(text: str) -> list[int]:
    try:
        steps = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected steps like 62,118, got {text!r}") from None
    if any(s < 0 for s in steps):
        raise argparse.ArgumentTypeError(f"steps are non-negative, got {text!r}")
    return steps


def _print_metrics(m: dict) -> None:
    width = max(len(k) for k in m)
    for k, v in m.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        print(f"  {k:<{width}}  {v}")


def cmd_sim(args) -> int:
    from firefight.evaluation.methods import MethodError, make_method
    scenario = load_scenario(path=args.scenario) if args.scenario else load_scenario(args.suite)
    try:
        method = make_method(args.method, scenario)
    except MethodError as e:
        print(f"firefight sim: {e}", file=sys.stderr)
        return 2
    injections = []
    if args.inject:
        from sim_node.injections import InjectionError, load_injections
        try:
            injections = load_injections(args.inject, scenario)
        except InjectionError as e:
            print(f"firefight sim: {e}", file=sys.stderr)
            return 2
    steps = args.render_steps or []
    t0 = time.perf_counter()
    try:
        result = method.run(args.seed, trace=args.trace, record=bool(args.render), injections=injections)
    except InjectionError as e:  # an injection the episode could not take (e.g. a fire out of reach)
        print(f"firefight sim: {e}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    m = result.metrics
    print(f"firefight sim: suite {scenario.name}, seed {args.seed}, method {method.name} "
          f"({method.flight_mode} flight), {m['steps']} steps in {wall:.2f} s")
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


def cmd_eval(args) -> int:
    from pathlib import Path

    from firefight.evaluation.harness import evaluate, parse_seeds, write_rows
    from firefight.evaluation.table import render_table
    from firefight.evaluation.methods import MethodError, parse_method
    try:
        seeds = parse_seeds(args.runs, args.seeds, args.seeds_file)
    except (ValueError, OSError) as e:
        print(f"firefight eval: {e}", file=sys.stderr)
        return 2
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if not methods:
        print("firefight eval: --methods names no method", file=sys.stderr)
        return 2
    for m in methods:
        try:
            parse_method(m)
        except MethodError as e:
            print(f"firefight eval: {e}", file=sys.stderr)
            return 2
    suite = None if args.scenario else args.suite
    if args.inject:
        from sim_node.injections import InjectionError, load_injections
        try:
            load_injections(args.inject, load_scenario(path=args.scenario) if args.scenario else load_scenario(suite))
        except InjectionError as e:
            print(f"firefight eval: {e}", file=sys.stderr)
            return 2
    rows = evaluate(methods, seeds, suite=suite, scenario_path=args.scenario, workers=args.workers,
                    progress=not args.quiet, injections_path=args.inject)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_rows(rows, out / "rows.csv")
    title = f"{args.scenario or args.suite}: {', '.join(methods)}"
    (out / "table.md").write_text(render_table(rows, title))
    failed = sum(r["status"] != "ok" for r in rows)
    print(f"firefight eval: {len(rows)} episodes ({failed} failed) -> {out / 'rows.csv'}, {out / 'table.md'}")
    return 0


def cmd_calibrate(args) -> int:
    from pathlib import Path

    from firefight.evaluation.calibrate import DEFAULT_METHODS, calibrate, paper_rows, render, speed_table, timeouts_table
    from firefight.evaluation.harness import parse_seeds
    from firefight.evaluation.methods import METHODS
    try:
        seeds = parse_seeds(args.runs, args.seeds, args.seeds_file)
    except (ValueError, OSError) as e:
        print(f"firefight calibrate: {e}", file=sys.stderr)
        return 2
    suites = [x.strip() for x in args.suites.split(",") if x.strip()] if args.suites else list(SUITES)
    bad = [x for x in suites if x not in SUITES]
    if bad:
        print(f"firefight calibrate: unknown suite(s) {', '.join(bad)}; known: {', '.join(SUITES)}", file=sys.stderr)
        return 2
    methods = [m.strip() for m in args.methods.split(",") if m.strip()] if args.methods else list(DEFAULT_METHODS)
    unknown = [m for m in methods if m.split("=", 1)[0] not in METHODS]
    if unknown:
        print(f"firefight calibrate: unknown method(s) {', '.join(unknown)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    results, bounds = calibrate(seeds, out, suites=suites, methods=methods, workers=args.workers,
                                scenario_dir=args.scenarios, progress=not args.quiet)
    speed = load_scenario("static").uav.cruise_speed_kmh
    extra = ""
    if "static" in bounds:
        extra += "\n## Cruise speed and the demo bound (static)\n\n" + speed_table(bounds["static"])
    extra += "\n## Timeouts\n\n" + timeouts_table(results)
    for path in args.include or []:
        extra += "\n" + Path(path).read_text()
    text = render(paper_rows(results, bounds, speed), seeds, args.title, extra)
    (out / "calibration.md").write_text(text)
    written = [out / "calibration.md"]
    if args.doc:
        Path(args.doc).write_text(text)
        written.append(Path(args.doc))
    print(f"firefight calibrate: {len(suites)} suites x {', '.join(methods)} x {len(seeds)} seeds -> "
          + ", ".join(map(str, written)))
    return 0


def cmd_plot(args) -> int:
    from pathlib import Path

    from firefight.evaluation.plots import plot_all
    if not Path(args.dir).is_dir():
        print(f"firefight plot: {args.dir} is not a folder of `firefight eval` results", file=sys.stderr)
        return 2
    written = plot_all(args.dir)
    if not written:
        print(f"firefight plot: nothing to draw in {args.dir} (no <suite>/rows.csv, no latency.json)", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    return 0


def cmd_diff(args) -> int:
    from sim_node.tracediff import first_divergence
    found = first_divergence(args.a, args.b)
    if found is None:
        print(f"identical: {args.a} and {args.b} (transport fields ignored)")
        return 0
    print(found)
    return 1


def cmd_spaces(args) -> int:
    from firefight.levels.config import load_levels
    levels = load_levels(args.capacities) if args.capacities else load_levels()
    caps = levels.capacities_for(args.suite)
    spaces = {
        "suite": args.suite,
        "capacities": {k: getattr(caps, k) for k in caps.__struct_fields__},
        "cca": {"observation": caps.cca_obs, "heads": {"base_per_hotspot_slot": [caps.hotspots, caps.bases]},
                "action_outputs": caps.cca_heads},
        "ba": {"observation": caps.ba_obs, "heads": {"uav": caps.ba_uavs, "hotspot": caps.ba_hotspots},
               "action_outputs": caps.ba_heads},
        "ua": {"observation": caps.ua_obs, "heads": {"macro": 5, "source": caps.ua_source_head},
               "action_outputs": caps.ua_heads},
        "flat_mappo_uav": {"observation": caps.flat_obs,
                           "heads": {"macro": 5, "source_or_hotspot": max(caps.ua_source_head, caps.flat_hotspot_head)},
                           "action_outputs": caps.flat_heads},
        "critic_input": {"global_state": caps.cca_obs, "cca_commands": caps.cca_heads,
                         "ba_commands": caps.bases * caps.ba_heads, "ua_commands": caps.uavs * caps.ua_heads,
                         "total": caps.critic},
    }
    if args.json:
        print(json.dumps(spaces, indent=2))
    else:
        for level in ("cca", "ba", "ua", "flat_mappo_uav"):
            s = spaces[level]
            print(f"{level:>15}: observation {s['observation']:>4}, action outputs {s['action_outputs']:>3}  {s['heads']}")
        c = spaces["critic_input"]
        print(f"{'critic input':>15}: {c['global_state']} + {c['cca_commands']} + {c['ba_commands']} + "
              f"{c['ua_commands']} = {c['total']}")
    return 0


def cmd_echo(args) -> int:
    from firefight_ros.tools import echo
    fields = [f.strip() for f in (args.field or "").split(",") if f.strip()]
    return echo(args.topic, once=args.once, fields=fields, domain_id=args.domain_id, timeout_s=args.timeout)


def cmd_topics(args) -> int:
    from firefight_ros.tools import topics
    return topics(domain_id=args.domain_id, wait_s=args.wait, as_json=args.json)


def cmd_inject(args) -> int:
    from firefight_ros.tools import inject
    fields = {"fire": ("x_km", "y_km", "intensity", "priority", "at_step"),
              "failure": ("uav", "repair_min", "repair_steps", "at_step"),
              "link": ("action", "base", "peer", "at_step"), "reset": ("suite", "seed")}[args.kind]
    return inject(args.kind, {f: getattr(args, f) for f in fields}, domain_id=args.domain_id, timeout_s=args.timeout)


# Subcommands that are programs of their own, with their own options: `firefight train ...` is
# `python training/train.py ...`, `firefight launch ...` is `python ros2_ws/launch.py ...`.
PROGRAMS = {"train": ("firefight.training.train", "train a policy (python training/train.py; --help for its options)"),
            "export": ("firefight.training.export", "export a policy folder (python training/export.py)"),
            "launch": ("firefight_ros.launcher", "run one episode on the ROS 2 node graph (python ros2_ws/launch.py)")}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in PROGRAMS:
        import importlib
        return importlib.import_module(PROGRAMS[argv[0]][0]).main(argv[1:])
    parser = argparse.ArgumentParser(prog="firefight", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (_, text) in PROGRAMS.items():
        sub.add_parser(name, help=text, add_help=False)
    p = sub.add_parser("sim", help="run one seeded episode and print its metrics")
    p.add_argument("--suite", choices=SUITES, default="static")
    p.add_argument("--scenario", metavar="FILE", help="your own scenario YAML (may `extends:` a suite)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--method", default="reference", metavar="NAME[=VALUE]",
                   help=f"the method to run, one of: {known_methods()} (firefight/evaluation/methods.py)")
    p.add_argument("--json", metavar="FILE", help="write the metrics as JSON")
    p.add_argument("--trace", metavar="FILE", help="write the per-step trajectory as JSON lines")
    p.add_argument("--render", metavar="PNG", help="draw the map at the end (and at --render-steps)")
    p.add_argument("--render-steps", metavar="T1,T2", type=_steps, help="also draw the map after these steps")
    p.add_argument("--inject", metavar="FILE", help="fires, failures and link cuts to inject (YAML list; docs/interfaces.md)")
    p.set_defaults(func=cmd_sim)
    p = sub.add_parser("eval", help="methods x suite x seeds in parallel: rows.csv and table.md")
    p.add_argument("--suite", choices=SUITES, default="static")
    p.add_argument("--scenario", metavar="FILE", help="your own scenario YAML instead of --suite")
    p.add_argument("--methods", default="reference,scripted", help="comma-separated method specs (as --method of sim)")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--runs", type=int, help="seeds 0..N-1 (the evaluation seeds)")
    seeds.add_argument("--seeds", help="e.g. 1000-1049 or 3,5,8")
    seeds.add_argument("--seeds-file", metavar="F", help="one integer per line")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--inject", metavar="FILE", help="the same injections in every episode (as sim --inject)")
    p.set_defaults(func=cmd_eval)
    p = sub.add_parser("calibrate", help="the assumed parts of the simulator against the paper's reported numbers")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--runs", type=int, help="seeds 0..N-1 (reporting)")
    seeds.add_argument("--seeds", help="e.g. 20000-20049 (choosing readings)")
    seeds.add_argument("--seeds-file", metavar="F", help="one integer per line")
    p.add_argument("--suites", help="comma-separated (default: every suite)")
    p.add_argument("--scenarios", metavar="DIR", help="a <suite>.yaml per suite to use instead of the shipped ones")
    p.add_argument("--methods", help="comma-separated (default: reference, scripted, greedy, astar_greedy)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--doc", metavar="FILE", help="also write the table there (e.g. docs/calibration.md)")
    p.add_argument("--include", metavar="FILE", action="append",
                   help="markdown appended to the report (e.g. the choices table); may repeat")
    p.add_argument("--title", default="Calibration against the paper's reported numbers")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("plot", help="the paper's comparison figures from `firefight eval` folders")
    p.add_argument("dir", help="a folder of <suite>/rows.csv (bench/run_suites.sh) and optional latency.json")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("diff", help="name the first step and field where two traces diverge")
    p.add_argument("a")
    p.add_argument("b")
    p.set_defaults(func=cmd_diff)
    p = sub.add_parser("spaces", help="observation, head and critic sizes of every level")
    p.add_argument("--capacities", metavar="FILE", help="a levels.yaml (default: the shipped one)")
    p.add_argument("--suite", choices=SUITES, default="static",
                   help="apply that suite's capacity block (e.g. scale-large)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_spaces)
    p = sub.add_parser("echo", help="print a graph topic's messages as JSON (like `ros2 topic echo`)")
    p.add_argument("topic", help="e.g. /firefight/cca/assignment, /firefight/uav_3/task (see `firefight topics`)")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--field", metavar="F[,F2]", help="only these fields, dotted paths (uav_x.3)")
    p.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID)")
    p.add_argument("--timeout", type=float, metavar="S", help="stop after S seconds")
    p.set_defaults(func=cmd_echo)
    p = sub.add_parser("topics", help="the running graph's topics with their publishers and subscribers")
    p.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID)")
    p.add_argument("--wait", type=float, default=3.0, metavar="S", help="seconds of discovery first (default 3)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_topics)
    p = sub.add_parser("inject", help="inject a fire, a failure or a link cut into a running graph (a service call)")
    kinds = p.add_subparsers(dest="kind", required=True)
    for kind, text in (("fire", "a new hotspot"), ("failure", "a UAV failure"), ("link", "cut or restore a link"),
                       ("reset", "restart the graph's episode on a seed")):
        k = kinds.add_parser(kind, help=text)
        k.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID)")
        k.add_argument("--timeout", type=float, default=20.0, metavar="S", help="give up after S seconds")
        k.set_defaults(func=cmd_inject)
        if kind != "reset":
            k.add_argument("--at-step", dest="at_step", type=int, help="the step it happens at (default: the next)")
        if kind == "fire":
            k.add_argument("--x-km", dest="x_km", type=float, required=True)
            k.add_argument("--y-km", dest="y_km", type=float, required=True)
            k.add_argument("--intensity", type=float, required=True)
            k.add_argument("--priority", type=int, help="1..10 (default 5)")
        elif kind == "failure":
            k.add_argument("--uav", type=int, required=True)
            repair = k.add_mutually_exclusive_group()
            repair.add_argument("--repair-min", dest="repair_min", type=float, help="default: the scenario's")
            repair.add_argument("--repair-steps", dest="repair_steps", type=int)
        elif kind == "link":
            k.add_argument("--action", choices=("cut", "restore"), required=True)
            k.add_argument("--base", type=int, required=True)
            k.add_argument("--peer", required=True, help="cca, uav_<i> (one of the base's UAVs) or all")
        else:
            k.add_argument("--seed", type=int, required=True)
            k.add_argument("--suite", help="default: the running one (another is refused unless it fits)")
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, LevelsError) as e:
        print(f"firefight: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
