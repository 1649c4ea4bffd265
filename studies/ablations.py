"""Ablations of Table 1 that need no new simulation code (issue 15, item 6).

    nice -n 10 python studies/ablations.py --data <study>/collect --out <study>/ablations \\
        [--coupled-data /work/runs/coupled-small] [--splits 3]

Over the first `--splits` of the config's object-wise splits (Table 1's, training/splits.py), each
row trained with the split's seed (train.seed + split) and tested on the split's test set:

1. The camera rows (vision, depth, vision + pose) at the config's input (the `cpu` preset: a
   0.25 m window about the grasp, resized 96 / cropped 84) against the old input they had before
   issue 14: the whole frame (data.rgb_crop_box and data.depth_crop_box the full image, read
   from the dataset) resized 56 / cropped 48. Same data, same splits, same seeds: only the
   camera input differs.
2. The tactile rows (tactile, tactile + vision) on --data (the default catalog: friction,
   micro-texture and gloss drawn independently within a material) and on --coupled-data, a
   second collection of the same objects with the catalog's PROPERTY_COUPLING = 1.0 (one latent
   finish sets all three, so the gel's texture relief reads friction: the catalog of before
   issue 15). `drake-grasp collect` has no coupling option: the coupled collection is made from a
   checkout with `PROPERTY_COUPLING = 1.0` in drake_grasp/objects/catalog.py (its source hash
   re-keys the object cache, so the two catalogs' models never mix), with the same collect
   command and seed as --data; docs/decisions.md, "Learning curves and ablations (issue 15)".
   Without --coupled-data the coupled column is left out and the table says how to fill it.

Writes into --out: <condition>/split-K/<variant>/ (each run; a run with a result.json for the
same data, config, trials and seed is reused, so an interrupted study resumes), ablations.json
and ablations.md, which the study's report embeds when it is in <study>/ablations
(studies/reproduction/report.py). Not a study stage (its time budget).
"""

import argparse
import dataclasses as dc
from pathlib import Path

from drake_grasp import storage
from studies import training_runs as runs
from training.config import ImageSize, load_config

RESULT = "ablations"
CAMERA_ROWS = ("vision", "depth", "vision_pose")
TACTILE_ROWS = ("tactile", "tactile_vision")
OLD_FRONT = ImageSize(resize=56, crop=48)  # the cpu preset's front input before issue 14 (the GelSight size)


def frame_shapes(store, trials) -> dict:
    """{'rgb': (H, W), 'depth': (H, W)} of the dataset's front frames (those it records)."""
    keys = [f"{name}/ta" for name in ("rgb", "depth") if store.has(f"{name}/ta")]
    images = store.read(int(trials[0]), keys)
    return {key.split("/")[0]: tuple(images[key].shape[:2]) for key in keys}


def whole_frame_config(config, shapes: dict):
    """`config` with the old front input: the whole frame, resized 56 / cropped 48."""
    boxes = {f"{name}_crop_box": [0, 0, height, width] for name, (height, width) in shapes.items()}
    data = dc.replace(config.data, rgb=dc.replace(OLD_FRONT), depth=dc.replace(OLD_FRONT), **boxes)
    return dc.replace(config, name=f"{config.name}+whole-frame-48", data=data)


def _condition_jobs(name, data, variants, config, splits, trials, out: Path) -> list:
    run_config = runs.job_config(config, cached=config.data.resize_cache)
    cache = runs.cache_for(data, trials, run_config, out / name / "resize_cache") if variants else None
    trunks = runs.trunk_cache_for(data, trials, run_config, variants, out / name / "trunk_cache", cache)
    return [runs.run_spec(data=data, variant=variant, config=run_config, train_trials=split.train_trials,
                          test_trials=split.test_trials, seed=config.train.seed + split.index,
                          out_dir=out / name / f"split-{split.index}" / variant, cache=cache,
                          meta={"condition": name, "split": split.index}, trunk_cache=trunks)
            for split in splits for variant in variants]


def ablations(*, data, out: Path, config, splits: int, coupled_data=None) -> dict:
    out = Path(out)
    store, trials = runs.dataset_trials(data)
    every = runs.preset_splits(store, trials, config)
    if not 1 <= splits <= len(every):
        raise ValueError(f"--splits: 1 to the config's {len(every)} (evaluate.splits), got {splits}")
    chosen = every[:splits]
    cameras = runs.trainable(store, CAMERA_ROWS, "ablations")
    tactile = runs.trainable(store, TACTILE_ROWS, "ablations")
    old = whole_frame_config(config, frame_shapes(store, trials))
    jobs = _condition_jobs("preset", data, [*cameras, *tactile], config, chosen, trials, out)
    jobs += _condition_jobs("whole-frame-48", data, cameras, old, chosen, trials, out)
    coupled_splits = []
    if coupled_data is not None:
        coupled_store, coupled_trials = runs.dataset_trials(coupled_data)
        coupled_splits = runs.preset_splits(coupled_store, coupled_trials, config)[:splits]
        coupled_rows = runs.trainable(coupled_store, TACTILE_ROWS, "ablations (coupled)")
        jobs += _condition_jobs("coupled", coupled_data, coupled_rows, config, coupled_splits, coupled_trials, out)
    results = runs.run_all(jobs, config.evaluate.jobs)

    def accuracies(condition, variant):
        return [r["accuracy"] for r in results if r["condition"] == condition and r["variant"] == variant]

    result = {"data": str(data), "coupled_data": None if coupled_data is None else str(coupled_data),
              "config": config.to_dict(), "whole_frame_config": old.to_dict(),
              "splits": [s.summary() for s in chosen], "coupled_splits": [s.summary() for s in coupled_splits],
              "camera_rows": {v: {"preset": accuracies("preset", v), "whole_frame_48": accuracies("whole-frame-48", v)}
                              for v in cameras},
              "tactile_rows": {v: {"independent": accuracies("preset", v), "coupled": accuracies("coupled", v)}
                               for v in tactile},
              "runs": [{k: v for k, v in r.items() if k != "key"} for r in results]}
    storage.write_text(out / f"{RESULT}.md", markdown(result))
    storage.write_json(out / f"{RESULT}.json", result, indent=1)  # last: the ablations are finished
    return result


def markdown(result: dict) -> str:
    n = len(result["splits"])
    front = result["config"]["data"]["rgb"]
    lines = [f"Test accuracy (%, mean +- standard error over {n} object-wise split{'s' if n > 1 else ''}), data "
             f"`{Path(result['data']).name}`, config `{result['config']['name']}`.", "",
             f"Camera input: the config's ({result['config']['data']['crop_about']} crop, resize {front['resize']} / "
             f"crop {front['crop']}) against the old whole frame at resize {OLD_FRONT.resize} / crop {OLD_FRONT.crop}.",
             "", "| network | config's input | whole frame, 48 px |", "|---|---|---|"]
    for variant, row in result["camera_rows"].items():
        lines.append(f"| {variant} | {runs.cell(row['preset'])} | {runs.cell(row['whole_frame_48'])} |")
    lines += ["", "Object properties: friction, micro-texture and gloss independent within a material (the default "
              "catalog) against coupled (PROPERTY_COUPLING = 1.0, one finish sets all three).", ""]
    if result["coupled_data"] is None:
        lines += ["| network | independent |", "|---|---|"]
        lines += [f"| {v} | {runs.cell(row['independent'])} |" for v, row in result["tactile_rows"].items()]
        lines += ["", "Coupled: not run (no `--coupled-data`; studies/ablations.py's docstring says how to "
                  "collect it)."]
    else:
        lines += [f"| network | independent | coupled (`{Path(result['coupled_data']).name}`) |", "|---|---|---|"]
        lines += [f"| {v} | {runs.cell(row['independent'])} | {runs.cell(row['coupled'])} |"
                  for v, row in result["tactile_rows"].items()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True, help="a collected dataset (the default catalog)")
    parser.add_argument("--out", required=True, type=Path, help="where the runs, their caches and the table go")
    parser.add_argument("--coupled-data", help="the same collection made with PROPERTY_COUPLING = 1.0")
    parser.add_argument("--splits", type=int, default=3, help="the first N of the config's object-wise splits")
    runs.add_config_arguments(parser)
    args = parser.parse_args(argv)
    try:
        result = ablations(data=args.data, out=args.out, config=load_config(args.config, args.set),
                           splits=args.splits, coupled_data=args.coupled_data)
    except (ValueError, FileNotFoundError) as error:
        parser.exit(2, f"ablations: {error}\n")
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
