"""How many optimiser steps do the cpu preset's heads need? Held-out accuracy and loss against
steps, from a Table 1 run's histories (docs/decisions.md, "Training that converges (issue 28)").

    drake-grasp table1 --data DATA --out RUN --config cpu --set train.steps=4000
    python studies/step_budget.py RUN

Every network of every split records, every train.select_every steps, its loss on the training
batches since the last record and its loss and accuracy on the training objects held out for the
temperature (training/frozen.py). This prints, per network, those figures averaged over the
splits at each record, and the step each split's model selection kept (lowest held-out loss).
"""

import argparse
import json
from pathlib import Path

import numpy as np


def histories(run: Path) -> dict:
    """{network: [history of split 0, of split 1, ...]} from RUN/split-k/<network>/metrics.json."""
    found = {}
    for metrics_path in sorted(run.glob("split-*/*/metrics.json")):
        metrics = json.loads(metrics_path.read_text())
        if metrics.get("history"):
            found.setdefault(metrics_path.parent.name, []).append(metrics)
    return found


def curve_lines(network: str, runs: list, every: int) -> list:
    steps = [h["step"] for h in runs[0]["history"]]
    rows = [f"### {network} ({len(runs)} splits; kept steps {', '.join(str(m['kept_step']) for m in runs)}; "
            f"test accuracy {100 * np.mean([m['test_accuracy'] for m in runs]):.1f})", "",
            "| step | training loss | held-out loss | held-out accuracy (%) | training accuracy, running (%) |",
            "|---|---|---|---|---|"]
    for i, step in enumerate(steps):
        if step % every and i != len(steps) - 1:
            continue
        at = [m["history"][i] for m in runs if len(m["history"]) > i]
        mean = {key: np.mean([h[key] for h in at]) for key in ("loss", "heldout_loss", "heldout_accuracy",
                                                               "train_accuracy_running")}
        rows.append(f"| {step} | {mean['loss']:.3f} | {mean['heldout_loss']:.3f} | "
                    f"{100 * mean['heldout_accuracy']:.1f} "
                    f"| {100 * mean['train_accuracy_running']:.1f} |")
    return rows + [""]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a Table 1 output folder")
    parser.add_argument("--every", type=int, default=500, help="print every this many steps (default 500)")
    args = parser.parse_args(argv)
    found = histories(args.run)
    if not found:
        raise SystemExit(f"{args.run}: no training histories (split-*/<network>/metrics.json with 'history')")
    for network, runs in found.items():
        print("\n".join(curve_lines(network, runs, args.every)))


if __name__ == "__main__":
    main()
