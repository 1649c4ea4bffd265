"""Does where the object sits in the grasp window reach a frozen-trunk vision network? A synthetic
measurement of the readers (docs/decisions.md, "Training that converges (issue 28)").

    python studies/position_cue.py --out /tmp/position_cue

The task (training/synthetic.py, front_cue="centring"): the camera sees the object but not the
gripper; success is a grasp within 1 cm of the object's centre, failure one 3-5 cm beside it, so
the one cue is the object's position in the window cropped about the grasp. For each reader
(trunk stride, grid: 0 is global pooling) and each training-only shift (pixels each way of the
96 px crop), the cpu preset's vision network is trained on one object-wise fold (12 objects,
1,500 steps) and tested on the other 4 objects; the last row moves the window itself across the
jaw by up to 4 cm in every trial, training and test alike. Prints held-out accuracy per cell.
Finished runs (their metrics.json) are reused.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from drake_grasp.dataset import Dataset
from training.config import load_config
from training.splits import object_folds
from training.synthetic import write_synthetic_dataset
from training.train import train

READERS = ((32, 0), (32, 3), (16, 0), (16, 6))  # (trunk stride, spatial grid)
SHIFTS_PX = (0, 18)
CROP_PX, WINDOW_M, JITTER_M, STEPS = 96, 0.25, 0.04, 1500


def centring_data(directory: Path, jitter_m: float) -> Path:
    if (directory / "manifest.json").exists():
        return directory
    return write_synthetic_dataset(directory, trials=400, objects=16, seed=3, rgb_shape=(90, 160),
                                   depth_shape=(53, 64), gelsight_shape=(30, 40), trials_per_shard=100,
                                   invalid_fraction=0.0, front_cue="centring", window_jitter_m=jitter_m)


def vision_accuracy(data: Path, out: Path, stride: int, grid: int, shift: int) -> float:
    if (out / "metrics.json").exists():
        return json.loads((out / "metrics.json").read_text())["test_accuracy"]
    store = Dataset(data)
    trials = np.flatnonzero(store.column("valid"))
    split = object_folds(trials, store.column("object_id"), folds=4, seed=0)[0]
    config = load_config("cpu", [f"data.rgb.resize={CROP_PX + 2 * shift}", f"data.rgb.crop={CROP_PX}",
                                 f"data.rgb.max_shift={shift}", "data.rgb.flip=false", "data.num_workers=0",
                                 "data.resize_cache=false", f"model.trunk_stride={stride}",
                                 f"model.spatial_grid={grid}", f"train.steps={STEPS}", "train.select_every=50",
                                 f"train.views={1 if shift == 0 else 4}"])
    metrics = train(data_dir=data, variant="vision", out_dir=out, config=config, train_trials=split.train_trials,
                    test_trials=split.test_trials, progress=False)
    return metrics["test_accuracy"]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    out = parser.parse_args(argv).out
    data = centring_data(out / "data", 0.0)
    print("| reader | " + " | ".join(f"training shift up to {s} px ({s * WINDOW_M / (CROP_PX + 2 * s) * 100:.1f} cm)"
                                      for s in SHIFTS_PX) + " |")
    print("|---|" + "---|" * len(SHIFTS_PX))
    for stride, grid in READERS:
        cells = [vision_accuracy(data, out / f"s{stride}-g{grid}-shift{s}", stride, grid, s) for s in SHIFTS_PX]
        reader = f"stride {stride}, " + ("global pooling" if grid == 0 else f"{grid} x {grid} grid")
        print(f"| {reader} | " + " | ".join(f"{c:.2f}" for c in cells) + " |", flush=True)
    jittered = centring_data(out / "data-jittered", JITTER_M)
    moved = vision_accuracy(jittered, out / "s16-g6-jittered", 16, 6, 0)
    print(f"| stride 16, 6 x 6 grid, the window moved up to {JITTER_M * 100:.0f} cm in every trial | {moved:.2f} | |")


if __name__ == "__main__":
    main()
