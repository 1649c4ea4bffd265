"""Benchmark: grasp selection on held-out objects: wall time, attempts per trial, where time goes.

    python benchmarks/bench_selection.py --models RUN1,RUN2 [--objects heldout] [--trials-per-object 2]
                                         [--workers 2] [--proposers random] [--json FILE]
                                         [--old 'procedure: {end_still_hold: false}']

Runs the data-collection baseline and each model (the default scenario) on the same seeded plan
in a fresh temporary folder, and prints per scheme: success, mean attempts per trial, closures per
second (wall), wall time, worker seconds per trial and per closure, the share of it inside the
model, and the projected wall time of the full paper-sized evaluation (12 objects x 10 trials) at
this scheme's measured attempts per trial. The projection assumes the subset's mix of objects and
attempts is representative; `--trials-per-object 10 --objects heldout` measures the real thing.

`--old YAML` (a scenario override, as a scenario file takes it) runs every scheme first with it
and then with the defaults, back to back in this one process so that both see the same machine
load, and prints the ratio new/old of closures/s and of worker seconds per closure; the old
runs' rows are marked `old`, and `--json` and the projected total are the defaults' runs.
"""

import argparse
import dataclasses as dc
import json
import tempfile
import time

from drake_grasp.objects import resolve_objects
from drake_grasp.selection.runner import EvaluationPlan, Scheme, evaluate
from training.scorer import (
    CHECKPOINTS,  # imports torch and torchvision before any render, as it must
)

PAPER_TRIALS = 12 * 10


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", default="", help="comma-separated training runs (the baseline always runs)")
    parser.add_argument("--objects", default="heldout")
    parser.add_argument("--trials-per-object", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--proposers", default="random")
    parser.add_argument("--threshold", type=float, default=0.9)
    parser.add_argument("--max-attempts", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="keep the evaluation folders here (default: a temporary one)")
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    parser.add_argument("--old", default=None,
                        help="also run every scheme with this scenario override first, and compare")
    args = parser.parse_args()
    plan = EvaluationPlan(object_ids=resolve_objects(args.objects), trials_per_object=args.trials_per_object,
                          seed=args.seed)
    settings = {"": plan} if args.old is None else {"old": dc.replace(plan, scenario_yaml=args.old), "": plan}
    schemes = [Scheme("baseline", threshold=args.threshold, max_attempts=args.max_attempts)]
    for model in filter(None, args.models.split(",")):
        for proposer in args.proposers.split(","):
            schemes.append(Scheme(model, proposer=proposer, threshold=args.threshold, max_attempts=args.max_attempts,
                                  loader=CHECKPOINTS))
    trials = len(plan.object_ids) * plan.trials_per_object
    print(f"{trials} trials per scheme ({len(plan.object_ids)} objects x {plan.trials_per_object}), "
          f"{args.workers} workers")
    results, start = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        root = args.out or scratch
        for k, scheme in enumerate(schemes):
            for setting, setting_plan in settings.items():
                s = evaluate(setting_plan, scheme, f"{root}/{k}-{scheme.name()}{'-' + setting if setting else ''}",
                             workers=args.workers, progress=False, reuse=args.out is not None)
                r = _row(s, scheme)
                print(f"{r['scheme'] + (' ' + setting if setting else ''):>20s}: success {r['success']:.0%}, "
                      f"{r['mean_attempts']:.2f} attempts per trial (max {r['max_attempts_used']}, {r['gave_up']} "
                      f"gave up); {r['closures_per_second']:.3f} closures/s, {r['wall_seconds']:.0f} s wall, "
                      f"{r['worker_seconds_per_trial']:.1f} worker-s per trial, {r['seconds_per_attempt']:.1f} per "
                      f"closure ({r['model_share']:.1%} in the model); 12 x 10 trials: about "
                      f"{r['projected_paper_wall_minutes']:.0f} min", flush=True)
                if setting:
                    old = r
                    continue
                results.append(r)
                if args.old is not None:
                    print(f"{'':>20s}  new/old: closures/s x{r['closures_per_second'] / old['closures_per_second']:.2f}"
                          f", worker-s per closure x{r['seconds_per_attempt'] / old['seconds_per_attempt']:.2f}",
                          flush=True)
    total = sum(r["projected_paper_wall_minutes"] for r in results)
    print(f"measured {time.perf_counter() - start:.0f} s in all; the paper's Table 2 with these schemes: "
          f"about {total:.0f} min with {args.workers} workers")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"plan": plan.identity(), "workers": args.workers, "schemes": results,
                       "projected_table2_minutes": total}, f, indent=1)


def _row(s: dict, scheme: Scheme) -> dict:
    """One evaluation's figures, from its summary (runner.evaluate)."""
    return {"scheme": s["name"], "model": scheme.model, "success": s["total_success"],
            "mean_attempts": s["mean_attempts"], "max_attempts_used": s["max_attempts_used"],
            "gave_up": s["status_counts"]["gave_up"], "wall_seconds": s["wall_seconds"],
            "closures_per_second": s["attempts_total"] / s["wall_seconds"],
            "worker_seconds_per_trial": s["worker_seconds"] / s["trials"],
            "seconds_per_attempt": s["seconds_per_attempt"],
            "model_share": s["score_seconds"] / max(s["worker_seconds"], 1e-9),
            "projected_paper_wall_minutes": s["wall_seconds"] / s["trials"] * PAPER_TRIALS / 60}


if __name__ == "__main__":
    main()
