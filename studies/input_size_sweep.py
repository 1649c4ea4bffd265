"""How large must the `cpu` preset's front-camera inputs be? A measured sweep at the small scale.

    nice -n 10 python studies/input_size_sweep.py --data /work/runs/camera-small --out /tmp/sweep \\
        --sizes 48,64,96,128,184 --variants vision,depth --splits 2

For each resize S (crop = round(S * 224 / 256), the paper's 256/224 ratio; RGB and depth both
sized S, GelSight left at the preset's) it trains each variant on the first `--splits`
object-wise splits (training/splits.py; the cpu preset otherwise unchanged, two one-thread runs
at a time as Table 1 runs them) and prints a table: S, the pixel extent of a 7 cm object at the
workspace centre and of a 1 cm sideways gripper offset after the resize (colour camera, depth
camera), per variant the test accuracy (mean +- SD over the splits) and the CPU seconds per
training run, and the estimated Table 1 + retraining time of the small study at that size.

The rule that picks the preset's size (docs/decisions.md, "(issue 14)"):
1. the size must show the 7 cm object >= 20 px wide and the 1 cm offset >= 2 px in both front
   cameras (issue 14's requirement; no size below it is eligible, whatever its accuracy);
2. among those, the smallest whose accuracy for every variant is within one SD (over the
   splits) of that variant's best eligible size;
3. its estimated Table 1 + retraining time should fit `--budget-min` (the small study's ~45 min
   on 2 cores less its other stages); the script says so when it does not.
Finished runs (their sweep.json) are reused, so an interrupted sweep resumes.
"""

import argparse
import dataclasses as dc
import json
import time
from pathlib import Path

import numpy as np

from drake_grasp import camera_view, rig
from drake_grasp.dataset import Dataset
from drake_grasp.pool import run_tasks
from training import transforms
from training.cache import ResizedCache, build_cache
from training.config import ImageSize, load_config
from training.dataset import valid_trials
from training.splits import evaluation_splits
from training.train import train

OBJECT_M, OFFSET_M = 0.07, 0.01  # issue 14: a 7 cm object, a 1 cm sideways offset of the gripper
MIN_OBJECT_PX, MIN_OFFSET_PX = 20.0, 2.0
RESULT = "sweep.json"


def crop_for(resize: int) -> int:
    return int(round(resize * 224 / 256))


def sized_config(base, resize: int):
    size = ImageSize(resize=resize, crop=crop_for(resize))
    data = dc.replace(base.data, rgb=size, depth=dc.replace(size), num_workers=0)
    return dc.replace(base, data=data, train=dc.replace(base.train, threads=1))


def scale_at(config, resize: int) -> dict:
    """{camera: (7 cm object's width px, 1 cm offset px)} after the crop and a resize to `resize`."""
    out = {}
    centre = camera_view.WORKSPACE_CENTRE_M
    offset = np.array([[*centre, OBJECT_M / 2], [centre[0], centre[1] + OFFSET_M, OBJECT_M / 2]])
    for name, (width, height) in (("rgb", rig.KINECT_COLOR_SIZE_PX), ("depth", rig.KINECT_DEPTH_SIZE_PX)):
        camera = getattr(config.data, f"{name}_camera")
        # The crop box of a grasp at the object's mid-height there (the grasp window follows the
        # grasp; the workspace crop ignores the pose).
        box = transforms.crop_box(config.data, name, (height, width), [*centre, OBJECT_M / 2, 1.0, 0.0, 0.0, 0.0])
        kw = dict(width=width, height=height, box=box, resize=resize)
        obj = camera_view.extent_after_resize(camera_view.cube_corners(centre, OBJECT_M), camera, **kw)[0]
        off = camera_view.extent_after_resize(offset, camera, **kw)[0]
        out[name] = (float(obj), float(off))
    return out


def _run(job: dict) -> dict:
    """One training run; its accuracy and the CPU seconds it took (process time, one thread)."""
    result_path = Path(job["out_dir"]) / RESULT
    if result_path.is_file():
        return json.loads(result_path.read_text())
    cpu, wall = time.process_time(), time.perf_counter()
    metrics = train(data_dir=job["data"], variant=job["variant"], out_dir=job["out_dir"], config=job["config"],
                    train_trials=job["train"], test_trials=job["test"], seed=job["seed"], progress=False,
                    cache=ResizedCache(job["cache"]))
    result = {"size": job["size"], "variant": job["variant"], "split": job["split"],
              "accuracy": metrics["test_accuracy"], "cpu_s": time.process_time() - cpu,
              "wall_s": time.perf_counter() - wall}
    result_path.write_text(json.dumps(result))
    return result


def sweep(data, out: Path, sizes, variants, splits: int, base) -> list:
    store = Dataset(data)
    trials = valid_trials(store)
    chosen = evaluation_splits(trials, store.column("object_id"), base.evaluate)[:splits]
    caches = {}
    for size in sizes:
        caches[size] = out / f"size-{size}" / "resize_cache"
        build_cache(data, trials, sized_config(base, size).data, caches[size], progress=False)
    # Split by split (a stopped sweep has whole splits to show), the largest size first (the two
    # workers then finish together).
    jobs = [dict(data=str(data), variant=variant, size=size, split=split.index, config=sized_config(base, size),
                 out_dir=str(out / f"size-{size}" / f"split-{split.index}" / variant),
                 train=split.train_trials, test=split.test_trials, seed=base.train.seed + split.index,
                 cache=str(caches[size]))
            for split in chosen for size in reversed(sizes) for variant in variants]
    return list(run_tasks(_run, jobs, workers=max(1, base.evaluate.jobs)))


def summarise(results: list, sizes, variants) -> dict:
    """{size: {variant: (mean accuracy, SD, mean CPU s per run)}}."""
    table = {}
    for size in sizes:
        table[size] = {}
        for variant in variants:
            rows = [r for r in results if r["size"] == size and r["variant"] == variant]
            acc = np.array([r["accuracy"] for r in rows])
            table[size][variant] = (float(acc.mean()), float(acc.std(ddof=1)) if len(acc) > 1 else 0.0,
                                    float(np.mean([r["cpu_s"] for r in rows])))
    return table


def table1_minutes(table, size, gel_seconds: float, cores: int = 2) -> float:
    """The small study's Table 1 (3 splits) + retraining estimated from the measured runs: per split
    vision, vision + pose and tactile + vision's camera branch read the colour camera at `size`,
    depth the depth camera, and the GelSight networks (tactile, L, R and tactile + vision's gel
    branch, about three runs' worth) the pads at the preset's size; the retraining adds vision and
    tactile + vision on about 1.25 times the trials. Two one-thread runs share the two cores."""
    vision = table[size].get("vision", (0, 0, 0))[2]
    depth = table[size].get("depth", (0, 0, vision))[2]
    per_split = 3 * vision + depth + 3 * gel_seconds
    retrain = 1.25 * (2 * vision + gel_seconds)
    return (3 * per_split + retrain) / cores / 60


def pick(table, scales, sizes, variants) -> tuple:
    """(size, why) by the module docstring's rule 1-2."""
    eligible = [s for s in sizes if all(o >= MIN_OBJECT_PX and f >= MIN_OFFSET_PX for o, f in scales[s].values())]
    if not eligible:
        return None, (f"no swept size shows the object >= {MIN_OBJECT_PX:.0f} px and the offset "
                      f">= {MIN_OFFSET_PX:.0f} px")
    for size in eligible:
        close = all(table[size][v][0] >= max(table[s][v][0] for s in eligible) - table[size][v][1] for v in variants)
        if close:
            return size, f"the smallest size meeting the pixel requirement within one SD of the best ({eligible})"
    return eligible[-1], "no eligible size is within one SD of the best; the largest eligible"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True, help="a collected dataset (the small scale's 318 trials)")
    parser.add_argument("--out", required=True, type=Path, help="where the runs and their caches go")
    parser.add_argument("--sizes", default="48,64,96,128,184", help="resize values (crop = resize * 224 / 256)")
    parser.add_argument("--variants", default="vision,depth")
    parser.add_argument("--splits", type=int, default=2, help="the first N of the preset's object-wise splits")
    parser.add_argument("--budget-min", type=float, default=20.0,
                        help="minutes the small study can give Table 1 + retraining (45 less its other stages)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a training-config override on top of the cpu preset (e.g. train.epochs=1)")
    args = parser.parse_args(argv)
    base = load_config("cpu", args.set)
    sizes = sorted(int(s) for s in args.sizes.split(","))
    variants = args.variants.split(",")
    results = sweep(args.data, args.out, sizes, variants, args.splits, base)
    table = summarise(results, sizes, variants)
    scales = {size: scale_at(base, size) for size in sizes}
    # GelSight networks at the preset's pad size: the vision run's CPU time scaled by pixel count.
    gel_crop = base.data.gelsight.crop
    gel_seconds = table[sizes[0]][variants[0]][2] * (gel_crop / crop_for(sizes[0])) ** 2
    header = ["resize/crop", "7 cm obj px (rgb, depth)", "1 cm px (rgb, depth)"]
    header += [f"{v} acc % (mean +- SD)" for v in variants] + [f"{v} CPU s/run" for v in variants]
    header += ["Table 1 + retrain est. min"]
    lines = [f"{len(results)} runs, {args.splits} splits, data {args.data}", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for size in sizes:
        s = scales[size]
        cells = [f"{size}/{crop_for(size)}", f"{s['rgb'][0]:.1f}, {s['depth'][0]:.1f}",
                 f"{s['rgb'][1]:.2f}, {s['depth'][1]:.2f}"]
        cells += [f"{100 * table[size][v][0]:.1f} +- {100 * table[size][v][1]:.1f}" for v in variants]
        cells += [f"{table[size][v][2]:.0f}" for v in variants]
        cells += [f"{table1_minutes(table, size, gel_seconds):.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    size, why = pick(table, scales, sizes, variants)
    if size is None:
        lines += ["", f"pick: none ({why})"]
    else:
        minutes = table1_minutes(table, size, gel_seconds)
        fits = "fits" if minutes <= args.budget_min else "does NOT fit"
        lines += ["", f"pick: resize {size}, crop {crop_for(size)}: {why}; its Table 1 + retraining estimate "
                      f"{minutes:.1f} min {fits} the {args.budget_min:.0f} min budget"]
    print("\n".join(lines))
    # The study's report embeds this table (studies/reproduction/report.py, sweep_section).
    (args.out / "sweep.md").write_text("\n".join(lines) + "\n")
    return 0 if size is not None else 1


if __name__ == "__main__":
    raise SystemExit(main())
