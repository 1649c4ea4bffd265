"""How does test accuracy grow with the training data? Learning curves over Table 1's splits
(issue 15, item 4).

    nice -n 10 python studies/learning_curves.py --data <study>/collect --out <study>/learning-curves \\
        --fractions 0.125,0.25,0.5,1 --variants vision,depth,tactile,tactile_vision,indentation_svm,depth_geometry \\
        --splits 5

For each of the first `--splits` object-wise splits of the config (training/splits.py, drawn as
Table 1 draws them), the split's training objects are shuffled once with a generator seeded by
(`--subsample-seed`, split) and each fraction f keeps the first round(f * objects) of that order
(whole objects: a training object's grasps are all in or all out, as the split keeps them; at
least 2, which temperature calibration needs to hold one out; 1 with train.calibration=none).
The sets are therefore nested: a smaller fraction's objects are inside every larger one's. Each
variant (training/variants.py, and the scripted rows `indentation_svm` and `depth_geometry`, as
Table 1 fits them) is
trained on the kept trials with the split's seed (train.seed + split, as Table 1) and tested on
the split's full test set, so the test objects never enter any training set.

Writes into --out: split-K/fraction-F/<variant>/ (each run's checkpoint, metrics.json and
result.json; a run with a result.json for the same data, config, trials and seed is not trained
again, so an interrupted study resumes), learning_curves.json, learning_curves.md (fraction,
training objects and trials, per variant mean +- standard error over the splits, %) and
learning_curves.png (accuracy against training trials, log x, standard-error bars). The study's
report embeds learning_curves.md when it sits in <study>/learning-curves
(studies/reproduction/report.py); this is not a study stage (its time budget).
"""

import argparse
from pathlib import Path

import numpy as np

from drake_grasp import storage
from studies import training_runs as runs
from training import depth_geometry
from training.config import load_config
from training.evaluate import mean_and_stderr
from training.variants import VARIANTS

RESULT = "learning_curves"
DEFAULT_FRACTIONS = (0.125, 0.25, 0.5, 1.0)
DEFAULT_VARIANTS = ("vision", "depth", "tactile", "tactile_vision", runs.SVM, depth_geometry.KEY)


def parse_fractions(text: str) -> tuple:
    """'0.125,0.25,1' -> (0.125, 0.25, 1.0), each in (0, 1], distinct; ValueError naming a bad one."""
    try:
        fractions = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ValueError(f"--fractions: numbers in (0, 1] separated by commas, got {text!r}") from None
    if not fractions or any(not (0 < f <= 1) for f in fractions) or len(set(fractions)) != len(fractions):
        raise ValueError(f"--fractions: distinct numbers in (0, 1], got {text!r}")
    return tuple(sorted(fractions))


def parse_variants(text: str) -> tuple:
    variants = tuple(part.strip() for part in text.split(",") if part.strip())
    unknown = [v for v in variants if v not in VARIANTS and v not in runs.SCRIPTED]
    if not variants or unknown:
        raise ValueError(f"--variants: names of {', '.join([*VARIANTS, *runs.SCRIPTED])}, got {text!r}")
    return variants


def min_objects(config) -> int:
    """Temperature calibration holds training objects out (train.py calibration_split): it needs two."""
    return 1 if config.train.calibration == "none" else 2


def nested_objects(train_objects, fractions, *, seed: int, split: int, minimum: int = 1) -> dict:
    """{fraction: sorted tuple of the objects kept}: the first round(f * n) (at least `minimum`) of
    one permutation of `train_objects` seeded by (seed, split), so the sets are nested."""
    objects = np.array(sorted(train_objects))
    if len(objects) < minimum:
        raise ValueError(f"split {split}: {len(objects)} training objects, the subsets need at least {minimum}")
    order = objects[np.random.default_rng([seed, split]).permutation(len(objects))]
    return {f: tuple(sorted(order[:min(len(objects), max(minimum, round(f * len(objects))))].tolist()))
            for f in fractions}


def fraction_name(fraction: float) -> str:
    return f"fraction-{fraction:g}"


def learning_curves(*, data, out: Path, config, fractions, variants, splits: int, subsample_seed: int = 0) -> dict:
    out = Path(out)
    store, trials = runs.dataset_trials(data)
    variants = runs.trainable(store, variants, "learning curves")
    every = runs.preset_splits(store, trials, config)
    if not 1 <= splits <= len(every):
        raise ValueError(f"--splits: 1 to the config's {len(every)} (evaluate.splits), got {splits}")
    chosen = every[:splits]
    object_ids = store.column("object_id")
    networks = [v for v in variants if v not in runs.SCRIPTED]
    run_config = runs.job_config(config, cached=config.data.resize_cache)
    cache = runs.cache_for(data, trials, run_config, out / "resize_cache") if networks else None
    trunks = runs.trunk_cache_for(data, trials, run_config, networks, out / "trunk_cache", cache)
    scripted = {}
    if runs.SVM in variants:
        scripted[runs.SVM] = runs.svm_accuracy_of(data, trials, out, config)
    if depth_geometry.KEY in variants:
        scripted[depth_geometry.KEY] = runs.depth_geometry_accuracy_of(data, trials, config)
        if scripted[depth_geometry.KEY] is None:
            print(f"learning curves: not running {depth_geometry.KEY} (the dataset records no cylinder fit)")
            variants = tuple(v for v in variants if v != depth_geometry.KEY)
            del scripted[depth_geometry.KEY]
    subsets, jobs, scripted_rows = [], [], []
    for split in chosen:
        kept = nested_objects(split.train_objects, fractions, seed=subsample_seed, split=split.index,
                              minimum=min_objects(config))
        for fraction in fractions:
            train_trials = split.train_trials[np.isin(object_ids[split.train_trials], kept[fraction])]
            subsets.append({"split": split.index, "fraction": fraction, "objects": list(kept[fraction]),
                            "trials": len(train_trials)})
            meta = {"split": split.index, "fraction": fraction}
            for key, accuracy in scripted.items():
                scripted_rows.append({**meta, "variant": key, "train_trials": len(train_trials),
                                 "test_trials": len(split.test_trials),
                                 "accuracy": accuracy(train_trials, split.test_trials)})
            for variant in networks:
                jobs.append(runs.run_spec(data=data, variant=variant, config=run_config, train_trials=train_trials,
                                          test_trials=split.test_trials, seed=config.train.seed + split.index,
                                          out_dir=out / f"split-{split.index}" / fraction_name(fraction) / variant,
                                          cache=cache, meta=meta, trunk_cache=trunks))
    results = runs.run_all(jobs, config.evaluate.jobs) + scripted_rows
    rows = []
    for fraction in fractions:
        here = [s for s in subsets if s["fraction"] == fraction]
        row = {"fraction": fraction, "objects_per_split": [len(s["objects"]) for s in here],
               "trials_per_split": [s["trials"] for s in here], "variants": {}}
        for variant in variants:
            accuracies = [r["accuracy"] for r in results if r["fraction"] == fraction and r["variant"] == variant]
            mean, stderr = mean_and_stderr(accuracies)
            row["variants"][variant] = {"accuracy_per_split": accuracies, "mean": mean, "stderr": stderr}
        rows.append(row)
    result = {"data": str(data), "config": config.to_dict(), "fractions": list(fractions), "variants": list(variants),
              "subsample_seed": subsample_seed, "splits": [s.summary() for s in chosen], "subsets": subsets,
              "rows": rows, "runs": [{k: v for k, v in r.items() if k != "key"} for r in results]}
    storage.write_text(out / f"{RESULT}.md", markdown(result))
    plot(result, out / f"{RESULT}.png")
    storage.write_json(out / f"{RESULT}.json", result, indent=1)  # last: the study is finished
    return result


def markdown(result: dict) -> str:
    variants = result["variants"]
    n = len(result["splits"])
    lines = [f"Test accuracy (%, mean +- standard error over {n} object-wise split{'s' if n > 1 else ''}) against "
             f"the share of each split's training objects kept (nested subsets, seed {result['subsample_seed']}); "
             f"every run tested on its split's full test set. Data `{Path(result['data']).name}`, config "
             f"`{result['config']['name']}`.", "",
             "| fraction | training objects | training trials | " + " | ".join(variants) + " |",
             "|" + "---|" * (3 + len(variants))]
    for row in result["rows"]:
        cells = [f"{row['fraction']:g}", f"{np.mean(row['objects_per_split']):.1f}",
                 f"{np.mean(row['trials_per_split']):.1f}"]
        cells += [runs.cell(row["variants"][v]["accuracy_per_split"]) for v in variants]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Objects and trials are means over the splits."]
    return "\n".join(lines) + "\n"


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    x = [float(np.mean(row["trials_per_split"])) for row in result["rows"]]
    for variant in result["variants"]:
        ax.errorbar(x, [100 * row["variants"][variant]["mean"] for row in result["rows"]],
                    yerr=[100 * row["variants"][variant]["stderr"] for row in result["rows"]],
                    marker="o", capsize=3, label=variant)
    ax.set_xscale("log", base=2)
    ax.set_xticks(x, [f"{v:.0f}" for v in x])
    ax.minorticks_off()
    ax.set_xlabel("training trials (mean over splits, log scale)")
    ax.set_ylabel("test accuracy (%)")
    ax.set_title(f"Learning curves ({len(result['splits'])} object-wise splits, mean +- s.e.)")
    ax.legend()
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True, help="a collected dataset")
    parser.add_argument("--out", required=True, type=Path, help="where the runs, their cache and the table go")
    parser.add_argument("--fractions", default=",".join(f"{f:g}" for f in DEFAULT_FRACTIONS),
                        help="shares of each split's training objects to keep")
    parser.add_argument("--variants", default=",".join(DEFAULT_VARIANTS),
                        help=f"networks ({', '.join(VARIANTS)}) and/or {runs.SVM}")
    parser.add_argument("--splits", type=int, default=3, help="the first N of the config's object-wise splits")
    parser.add_argument("--subsample-seed", type=int, default=0, help="seeds each split's order of objects")
    runs.add_config_arguments(parser)
    args = parser.parse_args(argv)
    try:
        config = load_config(args.config, args.set)
        fractions, variants = parse_fractions(args.fractions), parse_variants(args.variants)
        result = learning_curves(data=args.data, out=args.out, config=config, fractions=fractions,
                                 variants=variants, splits=args.splits, subsample_seed=args.subsample_seed)
    except (ValueError, FileNotFoundError) as error:
        parser.exit(2, f"learning_curves: {error}\n")
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
