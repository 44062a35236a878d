"""Choose among the readings the text supports, on the calibration seeds only.

    python bench/calibration_choices.py --seeds 20000-20049 --out out/calib-choices

docs/assumptions.md, 'Calibration readings', lists the candidates with the words they rest on. In
two stages, each variant runs `firefight calibrate`'s target rows on the calibration seeds:
  1. the layout readings (base-to-source rule x fire-to-source range), on static: the demo's
     attainability by the planned-flight bound and the best rule method's median J;
  2. the one-UAV-per-hotspot reading (fixed or by intensity), under the layout chosen in stage 1,
     on the suites whose rows have targets.
The variant that passes the most target rows wins a stage; among equals, the one whose missed rows
lie nearest their pass bands (the summed excess beyond each band, relative to the paper's value). Writes choices.md (included in docs/calibration.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from firefight.evaluation.calibrate import bootstrap, calibrate, paper_rows, verdict
from firefight.evaluation.harness import parse_seeds

LAYOUTS = [  # (name, water overrides)
    ("every pair, bound", {"base_distance_rule": "every_pair", "fire_distance_km": [0, 75]}),
    ("every pair, attained", {"base_distance_rule": "every_pair", "fire_distance_km": [70, 75]}),
    ("base's nearest, bound", {"base_distance_rule": "base_nearest", "fire_distance_km": [0, 75]}),
    ("base's nearest, attained", {"base_distance_rule": "base_nearest", "fire_distance_km": [70, 75]}),
    ("source's nearest, bound", {"base_distance_rule": "source_nearest", "fire_distance_km": [0, 75]}),
    ("source's nearest, attained", {"base_distance_rule": "source_nearest", "fire_distance_km": [70, 75]}),
]
RELAX = [("fixed (one UAV)", {"uavs_per_hotspot_rule": "fixed"}),
         ("by intensity", {"uavs_per_hotspot_rule": "by_intensity"})]
TARGET_SUITES = ("static", "dynamic-low", "dynamic-high", "scale-small", "scale-medium")


def write_variant(folder: Path, suites, water: dict, hotspots: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for suite in suites:
        doc = {"extends": suite, "name": suite}
        if water:
            doc["water"] = water
        if hotspots:
            doc["hotspots"] = hotspots
        (folder / f"{suite}.yaml").write_text(yaml.safe_dump(doc))
    return folder


def score(rows) -> tuple[int, int, float, list[str]]:
    """(rows passed, target rows, summed relative excess beyond the bands of the missed ones, cells)."""
    passed, excess, cells = 0, 0.0, []
    targets = [r for r in rows if r.kind != "report"]
    for r in targets:
        est, se, lo, hi = bootstrap(r.ours, r.stat)
        v, band = verdict(est, se, r.paper, se if r.paper_se is None else r.paper_se, r.kind)
        passed += v == "pass"
        if r.kind == "equal":
            excess += max(0.0, abs(est - r.paper) - band) / max(1.0, abs(r.paper))
        else:  # one-sided: judged on the estimate
            excess += max(0.0, est - r.paper if r.kind == "at_most" else r.paper - est) / max(1.0, abs(r.paper))
        cells.append(f"{r.suite} {r.method}: {r.stat} {est:.1f} [{lo:.1f}, {hi:.1f}] vs {r.paper:g} ({v})")
    return passed, len(targets), excess, cells


def stage(name, variants, suites, methods, seeds, out, fixed_water=None, fixed_hot=None, workers=None):
    lines = [f"### {name}", "", "| reading | target rows passed | rows |", "|---|---|---|"]
    best = None
    for label, over in variants:
        water = dict(fixed_water or {}, **(over if "base_distance_rule" in over else {}))
        hot = dict(fixed_hot or {}, **(over if "uavs_per_hotspot_rule" in over else {}))
        tag = label.replace(" ", "_").replace("'", "").replace(",", "").replace("(", "").replace(")", "")
        folder = write_variant(out / "scenarios" / tag, suites, water, hot)
        results, bounds = calibrate(seeds, out / tag, suites=suites, methods=methods, workers=workers,
                                    scenario_dir=folder, progress=False)
        passed, n, excess, cells = score(paper_rows(results, bounds, 500.0))
        lines.append(f"| {label} | {passed}/{n} (excess {excess:.3f}) | {'<br>'.join(cells)} |")
        print(f"{name}: {label}: {passed}/{n}, excess {excess:.3f}", flush=True)
        if best is None or (passed, -excess) > (best[0], -best[1]):
            best = (passed, excess, label, over)
    lines += ["", f"Chosen: **{best[2]}**.", ""]
    return best[3], "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="20000-20049")
    ap.add_argument("--out", required=True)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    seeds = parse_seeds(None, args.seeds, None)
    out = Path(args.out)
    rules = ["reference", "scripted", "greedy", "astar_greedy"]
    layout, text1 = stage("Stage 1: layout readings (static)", LAYOUTS, ["static"], rules, seeds, out,
                          workers=args.workers)
    relax, text2 = stage("Stage 2: one UAV per hotspot (suites with targets)", RELAX, list(TARGET_SUITES),
                         rules, seeds, out, fixed_water=layout,
                         workers=args.workers)
    text = ("## Choices (calibration seeds " f"{seeds[0]}-{seeds[-1]})\n\n"
            "`python bench/calibration_choices.py --seeds " f"{args.seeds}` (docs/assumptions.md, 'Calibration "
            "readings'). Each row: the variant's target rows, statistic [bootstrap 95 % CI] against the paper.\n\n"
            + text1 + "\n" + text2)
    (out / "choices.md").write_text(text)
    print(f"wrote {out / 'choices.md'}; layout {layout}, relaxation {relax}")


if __name__ == "__main__":
    main()
