"""The classifier's regrasp advice: its cross-entropy search rates several batches of
adjustments at one Tb. Side by side in one run: the images' features computed once for the
search (ModelScorer.adjustment_rater, what the classifier does) against once per batch
(rate_adjustments per batch, what it did before).

    python benchmarks/bench_advice.py --model RUN --data REGRASP_DATA [--trials 8] [--rounds 3]

RUN: a regrasp model (drake-grasp train --regrasp-data ...); REGRASP_DATA: the regrasp
collection it was trained on, whose Ta and Tb images it reads. Prints milliseconds of one advice
(medians over the rounds) and checks that both give the same advice.
"""

import argparse
import statistics
import sys
import time

import numpy as np


def advice_ms(rate_for, observations, span, search, seed) -> tuple:
    """(ms per advice, advice list): rate_for(ta, tb, pose) -> rate(adjustments)."""
    from drake_grasp.adjustments import cross_entropy_search

    start, advice = time.perf_counter(), []
    for ta, tb, pose in observations:
        adjustment, probability = cross_entropy_search(rate_for(ta, tb, pose), np.random.default_rng(seed), span,
                                                       search, keep_current=False)
        advice.append((adjustment, probability))
    return 1e3 * (time.perf_counter() - start) / len(observations), advice


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True)
    parser.add_argument("--data", required=True)
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    import torch

    from drake_grasp.adjustments import AdjustmentRange, SearchSettings
    from drake_grasp.classifier import ADVICE_SEED
    from drake_grasp.dataset import Dataset
    from training.scorer import CHECKPOINTS

    torch.set_num_threads(1)
    data = Dataset(args.data)
    # The model reads the images of its data's sensors (a calibrated GelSight, say): those are the ones here.
    scorer = CHECKPOINTS.load(CHECKPOINTS.checkpoint(args.model), "cpu", threads=1, sensors=data.sensor_models())
    images = [name for name in scorer.modalities if name != "adjustment"]
    observations = []
    for i in np.flatnonzero(data.column("valid"))[: args.trials]:
        record = data.read(int(i), [f"{m}/{t}" for m in images for t in ("ta", "tb")] + ["gripper_pose_tb"])
        ta = {m: record[f"{m}/ta"] for m in images}
        tb = {m: record[f"{m}/tb"] for m in images}
        observations.append((ta, tb, record["gripper_pose_tb"]))
    span, search = AdjustmentRange(), SearchSettings()
    once, per_batch = [], []
    for _ in range(args.rounds):
        ms_new, new = advice_ms(scorer.adjustment_rater, observations, span, search, ADVICE_SEED)
        ms_old, old = advice_ms(lambda ta, tb, pose: (lambda a: scorer.rate_adjustments(ta, tb, pose, a)),
                                observations, span, search, ADVICE_SEED)
        once.append(ms_new)
        per_batch.append(ms_old)
    same = all(np.allclose(a[0], b[0]) and np.isclose(a[1], b[1]) for a, b in zip(new, old))
    print(f"{scorer.variant}, {len(observations)} observations, {args.rounds} rounds, one thread:")
    print(f"  features once per search:  {statistics.median(once):7.1f} ms per advice")
    print(f"  features once per batch:   {statistics.median(per_batch):7.1f} ms per advice")
    print(f"  ratio {statistics.median(once) / statistics.median(per_batch):.2f}; same advice: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
