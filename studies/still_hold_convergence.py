"""Does ending a still hold early (procedure.end_still_hold) change the collected labels?

    python studies/still_hold_convergence.py --trials 300 [--objects train] [--workers 2]
                                             [--out DIR] [--check-every 10] [--seed 0]

A paired study in one simulation per trial: each trial runs with the full hold (the reference)
while `GraspWorld.on_still` records the moment the hold becomes still (drake_grasp/still_hold.py)
and the object's height and pad forces then. Up to that moment the two settings simulate the same
steps, so the label the setting would give is the success rule applied there, not an estimate; every
`--check-every`-th trial is also simulated with the setting on, and its label and lift height must
equal the recorded ones (the study stops if not). Trial i is collection trial i on object i mod N
(its randomness is (seed, i) alone, as in a collection). Rows are appended to DIR/pairs.jsonl as
objects finish, and a rerun with the same DIR resumes.

It prints the table docs/decisions.md quotes (valid pairs, label agreement, success with either
setting and the reference's 95% Wilson interval, lift differences, simulated and CPU time per
trial) and whether issue 16's rule for an outcome-changing lever holds: labels agree on at least
98% of the pairs and the lever's success rate lies inside the reference's interval.
"""

import argparse
import dataclasses as dc
import json
import time
from pathlib import Path

import numpy as np

from drake_grasp.collection.trial import CollectionWorld, TrialSpec, object_description
from drake_grasp.collection.wear import gel_generations
from drake_grasp.pool import report, run_tasks, worker_state
from drake_grasp.scenario import load_scenario
from drake_grasp.stats import wilson_interval
from drake_grasp.world import grasp_succeeded
from studies.reproduction.scales import resolve_object_ids

AGREEMENT_NEEDED = 0.98  # issue 16: label agreement of an outcome-changing lever
LIFT_CHECK_TOLERANCE_M = 1e-9  # the real run against the recorded moment: the same steps


def _world(object_id: str) -> CollectionWorld:
    state = worker_state("still_hold")
    if state.get("object_id") != object_id:
        scenario = load_scenario()
        scenario.object = dc.replace(scenario.object, catalog_id=object_id, file="")
        state["world"], state["object_id"] = CollectionWorld(scenario, object_description(scenario)), object_id
    return state["world"]


def _timed_run(world: CollectionWorld, spec: TrialSpec):
    start = time.process_time()
    record = world.run(spec)
    return record, time.process_time() - start


def paired_trial(world: CollectionWorld, spec: TrialSpec, check: bool) -> dict:
    """One trial with the full hold, the still moment recorded; with `check`, also with the setting on."""
    grasp_world, still = world.world, {}

    def on_still(w):
        pad_forces = w.pad_forces()
        still.update(t_s=float(w.context.get_time()), z_m=float(w.object_pose().translation()[2]),
                     pad_forces=pad_forces, hold_start_s=w.state().mode_start_s)

    grasp_world.end_still_hold, grasp_world.on_still = False, on_still
    reference, cpu_s = _timed_run(world, spec)
    grasp_world.on_still = None
    row = {"index": spec.index, "object_id": spec.object_id, "valid": bool(reference.valid),
           "label_full": int(reference.label), "lift_full_m": float(reference.lift_height_m),
           "sim_full_s": reference.timings["sim_s"], "cpu_full_s": cpu_s, "still": bool(still)}
    if not reference.valid:
        return row
    if still:
        # lift = z(Tc) - z(Tb); the recorded moment's lift replaces z(Tc) by the height then.
        z_end = float(world.world.object_pose().translation()[2])
        lift_m = reference.lift_height_m - z_end + still["z_m"]
        lift_target_m = world.station.scenario.procedure.lift_m
        row.update(label_still=int(grasp_succeeded(lift_m, lift_target_m, still["pad_forces"])), lift_still_m=lift_m,
                   hold_still_s=still["t_s"] - still["hold_start_s"],
                   sim_still_s=still["t_s"])  # the trial would end there
    else:  # never still: the setting holds the full time, the outcome is the reference's
        row.update(label_still=row["label_full"], lift_still_m=row["lift_full_m"], sim_still_s=row["sim_full_s"])
    if check:
        grasp_world.end_still_hold = True
        lever, lever_cpu_s = _timed_run(world, spec)
        grasp_world.end_still_hold = False
        row.update(checked=True, cpu_still_s=lever_cpu_s, sim_still_run_s=lever.timings["sim_s"])
        if lever.label != row["label_still"] or abs(lever.lift_height_m - row["lift_still_m"]) > LIFT_CHECK_TOLERANCE_M:
            raise RuntimeError(f"trial {spec.index}: the run with end_still_hold gave label {lever.label}, lift "
                               f"{lever.lift_height_m} m; the recorded still moment {row['label_still']}, "
                               f"{row['lift_still_m']} m")
    return row


def _object_task(args):
    object_id, indices, seed, check_every = args
    world, rows = _world(object_id), []
    for i in indices:
        spec = TrialSpec(index=i, dataset_seed=seed, object_id=object_id, gel_generation=gel_generations(seed, i))
        rows.append(paired_trial(world, spec, check=i % check_every == 0))
        report(rows[-1])
    return rows


def summarize(rows: list) -> dict:
    pairs = [r for r in rows if r["valid"]]
    n = len(pairs)
    full = sum(r["label_full"] for r in pairs)
    still = sum(r["label_still"] for r in pairs)
    agree = sum(r["label_full"] == r["label_still"] for r in pairs)
    low, high = wilson_interval(full, n)
    checked = [r for r in pairs if r.get("checked")]
    out = {"trials": len(rows), "pairs": n, "agreement": agree / n, "success_full": full / n,
           "success_still": still / n, "reference_interval": [low, high],
           "ended_early": sum(r["still"] for r in pairs),
           "mean_abs_lift_diff_m": float(np.mean([abs(r["lift_full_m"] - r["lift_still_m"]) for r in pairs])),
           "max_abs_lift_diff_m": float(np.max([abs(r["lift_full_m"] - r["lift_still_m"]) for r in pairs])),
           "sim_full_s": float(np.mean([r["sim_full_s"] for r in pairs])),
           "sim_still_s": float(np.mean([r["sim_still_s"] for r in pairs])),
           "checked": len(checked),
           "cpu_full_checked_s": float(np.mean([r["cpu_full_s"] for r in checked])) if checked else float("nan"),
           "cpu_still_checked_s": float(np.mean([r["cpu_still_s"] for r in checked])) if checked else float("nan"),
           "disagreements": [{k: r[k] for k in ("index", "object_id", "label_full", "label_still", "lift_full_m",
                                                "lift_still_m")} for r in pairs if r["label_full"] != r["label_still"]]}
    out["passes"] = out["agreement"] >= AGREEMENT_NEEDED and low <= out["success_still"] <= high
    return out


def print_table(s: dict) -> None:
    low, high = s["reference_interval"]
    print("| setting | pairs | success | label agreement | mean / max abs lift diff | simulated s per trial |")
    print("|---|---|---|---|---|---|")
    print(f"| full hold (reference) | {s['pairs']} | {s['success_full']:.1%} (95% Wilson {low:.1%}-{high:.1%}) | - "
          f"| - | {s['sim_full_s']:.2f} |")
    print(f"| end_still_hold | {s['pairs']} | {s['success_still']:.1%} | {s['agreement']:.1%} | "
          f"{1000 * s['mean_abs_lift_diff_m']:.2f} / {1000 * s['max_abs_lift_diff_m']:.2f} mm | "
          f"{s['sim_still_s']:.2f} |")
    print(f"ended early: {s['ended_early']} of {s['pairs']}; checked by a real run: {s['checked']} trials, CPU "
          f"{s['cpu_full_checked_s']:.2f} s (full) vs {s['cpu_still_checked_s']:.2f} s (end_still_hold) per trial; "
          f"rule (agreement >= {AGREEMENT_NEEDED:.0%}, success inside the interval): "
          f"{'passes' if s['passes'] else 'FAILS'}")
    for d in s["disagreements"]:
        print(f"  disagrees: {d}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--objects", default="train")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--check-every", type=int, default=10)
    parser.add_argument("--out", default="still_hold_convergence")
    args = parser.parse_args()
    objects = resolve_object_ids(args.objects)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "pairs.jsonl"
    rows = [json.loads(line) for line in log.read_text().splitlines()] if log.is_file() else []
    done = {r["index"] for r in rows}
    by_object = {}
    for i in range(args.trials):
        if i not in done:
            by_object.setdefault(objects[i % len(objects)], []).append(i)
    tasks = [(object_id, indices, args.seed, args.check_every) for object_id, indices in by_object.items()]
    print(f"{args.trials} paired trials over {min(args.trials, len(objects))} objects: {len(done)} done, "
          f"{sum(map(len, by_object.values()))} to run", flush=True)
    progress = {"n": len(done)}

    def on_row(row):
        progress["n"] += 1
        if progress["n"] % 10 == 0:
            print(f"  {progress['n']}/{args.trials}", flush=True)

    with log.open("a") as f:
        for object_rows in run_tasks(_object_task, tasks, workers=args.workers, progress=on_row):
            for row in object_rows:
                f.write(json.dumps(row) + "\n")
            f.flush()
            rows.extend(object_rows)
    summary = summarize([r for r in rows if r["index"] < args.trials])
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print_table(summary)


if __name__ == "__main__":
    main()
