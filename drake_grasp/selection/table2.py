"""The paper's Table 2: grasp success per held-out object for the baseline and the models.

`run_table2` evaluates the data-collection baseline and each model (optionally also with the
cross-entropy proposer) on one paired plan, each into out/<scheme>/, and writes:
    table2.md     success per object (% of its trials) and in total, per scheme, plus attempts per
                  trial, wall time, each scheme against the baseline trial by trial, and the
                  statistics below
    table2.json   the same numbers, the objects' ids, the plan, every scheme's summary and the
                  statistics (`statistics`): per scheme the success rate with its Wilson 95%
                  interval, the share of lifted grasps that held, closures per trial and success
                  within k closures; every pair of schemes trial by trial with McNemar's exact p
                  (drake_grasp/stats.py)
    table2.png    per-object grouped bars, one colour per scheme
(holding the folder's lock, drake_grasp/locking.py; each file whole or not at all, storage.py).
"""

import time
from pathlib import Path

import numpy as np

from drake_grasp import stats, storage, variants
from drake_grasp.locking import output_lock
from drake_grasp.selection.regrasp_policy import DEFAULT_REGRASPS
from drake_grasp.selection.runner import EvaluationPlan, Scheme, evaluate, read_outcomes

BASELINE_LABEL = "Data collection"  # the paper's name for the scheme without a model


def label(name: str) -> str:
    """A scheme folder's name (runner.scheme_label) as Table 2 prints it: a network by its Table 1
    row's name (drake_grasp/variants.py; a network it does not know by its own)."""
    variant, *options = name.split("+")
    text = BASELINE_LABEL if variant == "baseline" else variants.label(variant)
    text += " (CEM search)" if "cem" in options else ""
    text += " (regrasp policy)" if "regrasp" in options else ""
    return text + (", plain sigmoid (the paper's rule)" if "raw" in options else "")


def paired(baseline: list, other: list) -> dict:
    """Trial-by-trial comparison of two schemes on the same plan: counts of the four cases and the
    exact two-sided McNemar (sign) test on the discordant trials."""
    key = {(o["object_id"], o["trial"]): o["success"] for o in baseline}
    both = only_other = only_baseline = neither = 0
    for o in other:
        b = key[(o["object_id"], o["trial"])]
        if b and o["success"]:
            both += 1
        elif o["success"]:
            only_other += 1
        elif b:
            only_baseline += 1
        else:
            neither += 1
    return {"both": both, "only_this": only_other, "only_baseline": only_baseline, "neither": neither,
            "mcnemar_p": stats.mcnemar_p(only_other, only_baseline)}


def scheme_statistics(outcomes: list, max_attempts: int) -> dict:
    """One scheme's Table 2 statistics from its trials (runner.TrialOutcome dicts)."""
    successes = sum(bool(o["success"]) for o in outcomes)
    lifted = [o for o in outcomes if o["status"] == "lifted"]
    held = sum(bool(o["success"]) for o in lifted)
    return {"trials": len(outcomes), "successes": successes, "success_rate": successes / len(outcomes),
            "wilson_95": list(stats.wilson_interval(successes, len(outcomes))),
            "lifted": len(lifted), "lifted_held": held,
            "precision": held / len(lifted) if lifted else None,  # of the grasps it accepted, the share that held
            "precision_wilson_95": list(stats.wilson_interval(held, len(lifted))) if lifted else None,
            "mean_closures": sum(o["attempts"] for o in outcomes) / len(outcomes),
            "success_within_k": stats.success_within([o["attempts"] for o in outcomes],
                                                     [o["success"] for o in outcomes], max_attempts)}


def statistics(outcomes: dict, max_attempts: int) -> dict:
    """`outcomes`: scheme folder -> its trials, all on one plan. Every scheme's statistics, and
    every pair of schemes trial by trial, each later one (a) against each earlier one (b): a - b
    with its paired standard error and McNemar's exact p."""
    names = list(outcomes)
    pairs = []
    for i, a in enumerate(names):
        for b in names[:i]:
            versus = paired(outcomes[b], outcomes[a])  # "only_this" is a, "only_baseline" is b
            n = sum(versus[k] for k in ("both", "only_this", "only_baseline", "neither"))
            pairs.append({"a": a, "b": b, "both": versus["both"], "only_a": versus["only_this"],
                          "only_b": versus["only_baseline"], "neither": versus["neither"],
                          "difference": (versus["only_this"] - versus["only_baseline"]) / n,
                          "difference_se": stats.paired_difference_se(versus["only_this"], versus["only_baseline"], n),
                          "mcnemar_p": versus["mcnemar_p"]})
    return {"schemes": {name: scheme_statistics(outcomes[name], max_attempts) for name in names}, "pairs": pairs}


def read_statistics(result: dict, folder) -> dict:
    """A table2.json's statistics; for a table written before they were recorded, computed from
    its schemes' trials.jsonl in `folder` (the same function, so the same numbers)."""
    if "statistics" in result:
        return result["statistics"]
    return statistics({row["scheme"]: read_outcomes(Path(folder) / row["scheme"]) for row in result["rows"]},
                      result["max_attempts"])


def run_table2(models, plan: EvaluationPlan, out_dir, *, loader=None, proposers=("random",),
               probabilities=("calibrated",), threshold=0.9, max_attempts=50, device="cpu", workers=1, progress=True,
               reobserve=True, backend="local", regrasp_models=(), regrasps=DEFAULT_REGRASPS) -> dict:
    """`models`: training run folders, made scorers by `loader` (training.scorer.CHECKPOINTS);
    every model runs with each of `proposers` and each of `probabilities` (runner.PROBABILITY_RULES:
    its calibrated probability, the paper's plain sigmoid); reobserve: every scheme re-images the
    scene between closures (runner.Scheme); backend: drake_grasp.pool's, for every scheme's
    evaluation (runner.evaluate). `regrasp_models`: regrasp models' run folders, each run with the
    regrasp policy (at most `regrasps` regrasps; regrasp_policy.py) under each of `probabilities`,
    paired with the other schemes trial by trial (issue 32)."""
    with output_lock(out_dir, "table2"):
        schemes = _schemes(models, regrasp_models, loader=loader, proposers=proposers, probabilities=probabilities,
                           threshold=threshold, max_attempts=max_attempts, device=device, reobserve=reobserve,
                           regrasps=regrasps)
        return _run_table2(schemes, plan, Path(out_dir), threshold=threshold, max_attempts=max_attempts,
                           workers=workers, progress=progress, reobserve=reobserve, backend=backend)


def _schemes(models, regrasp_models, *, loader, proposers, probabilities, threshold, max_attempts, device, reobserve,
             regrasps) -> list:
    schemes = [Scheme("baseline", threshold=threshold, max_attempts=max_attempts, reobserve=reobserve)]
    for model in models:
        for probability in probabilities:
            for proposer in proposers:
                schemes.append(Scheme(model, proposer=proposer, threshold=threshold, max_attempts=max_attempts,
                                      device=device, reobserve=reobserve, probability=probability, loader=loader))
    for model in regrasp_models:
        for probability in probabilities:
            schemes.append(Scheme(model, threshold=threshold, max_attempts=max_attempts, device=device,
                                  probability=probability, policy="regrasp", regrasps=regrasps, loader=loader))
    return schemes


def _run_table2(schemes, plan, out_dir: Path, *, threshold, max_attempts, workers, progress, reobserve,
                backend) -> dict:
    start = time.perf_counter()
    rows, names, folders = [], [], []
    for scheme in schemes:
        name = scheme.name()
        folder = name if name not in names else f"{name}-{len(names)}"  # two runs of one variant
        names.append(name)
        folders.append(folder)
        summary = evaluate(plan, scheme, out_dir / folder, workers=workers, progress=progress, backend=backend)
        rows.append(summary)
    outcomes = [read_outcomes(out_dir / folder) for folder in folders]
    for summary, mine in zip(rows[1:], outcomes[1:]):
        summary["vs_baseline"] = paired(outcomes[0], mine)
    for k, summary in enumerate(rows):  # each cross-entropy search against the same model's random search
        if summary["scheme"]["proposer"] != "random" and summary["scheme"].get("policy", "select") == "select":
            for j, other in enumerate(rows):
                if (other["scheme"]["model"] == summary["scheme"]["model"] and other["scheme"]["proposer"] == "random"
                        and _rule(other) == _rule(summary) and other["scheme"].get("policy", "select") == "select"):
                    summary["vs_random"] = paired(outcomes[j], outcomes[k])
    result = {"objects": list(plan.object_ids), "plan": plan.identity(), "threshold": threshold,
              "max_attempts": max_attempts, "reobserve": reobserve, "seconds": time.perf_counter() - start,
              "rows": [{"scheme": folder, "label": label(s["name"]), "model": s["scheme"]["model"],
                        "proposer": s["scheme"]["proposer"], "probability": _rule(s),
                        "policy": s["scheme"].get("policy", "select"), "regrasps": s["scheme"].get("regrasps"),
                        "per_object": {o: s["per_object"][o]["success_rate"] for o in plan.object_ids},
                        "total_success": s["total_success"], "mean_attempts": s["mean_attempts"],
                        "median_attempts": s["median_attempts"], "max_attempts_used": s["max_attempts_used"],
                        "status_counts": s["status_counts"], "wall_seconds": s["wall_seconds"],
                        "vs_baseline": s.get("vs_baseline"), "vs_random": s.get("vs_random"),
                        "reobservation": s.get("reobservation"), "retried_tasks": s.get("retried_tasks", [])}
                       for folder, s in zip(folders, rows)]}
    result["statistics"] = statistics(dict(zip(folders, outcomes)), max_attempts)
    plot(result, out_dir / "table2.png")
    storage.write_text(out_dir / "table2.md", markdown(result))
    storage.write_json(out_dir / "table2.json", result, indent=1)  # last: the table is finished
    return result


def _rule(summary: dict) -> str:
    """A scheme's probability rule ("calibrated" for evaluations made before the rule existed)."""
    return summary["scheme"].get("probability", "calibrated")


def _pct(value) -> str:
    return "n/a" if value is None else f"{100 * value:.0f}%"


def p_text(value: float) -> str:
    return "p < 0.001" if value < 0.001 else f"p = {value:.3f}"


WITHIN_K = (1, 2, 3, 5, 10, 25)  # the success-within-k table's columns below the cap (the cap is the last)


def _interval(low: float, high: float) -> str:
    return f"{100 * low:.0f}-{100 * high:.0f}%"


def statistics_lines(result: dict, statistics: dict, attempt: str = "closure") -> list:
    """Markdown for `statistics` (see `statistics`): per scheme, success within k, every pair."""
    labels = {row["scheme"]: row["label"] for row in result["rows"]}
    schemes = statistics["schemes"]
    lines = [f"| Scheme | success (Wilson 95% interval) | lifted grasps that held (Wilson 95%) | "
             f"{attempt}s per trial (mean) |", "|---|---|---|---|"]
    for name, v in schemes.items():
        held = (f"{v['lifted_held']} of {v['lifted']}: {_pct(v['precision'])} ({_interval(*v['precision_wilson_95'])})"
                if v["lifted"] else "none lifted")
        lines.append(f"| {labels[name]} | {v['successes']} of {v['trials']}: {_pct(v['success_rate'])} "
                     f"({_interval(*v['wilson_95'])}) | {held} | {v['mean_closures']:.1f} |")
    cap = result["max_attempts"]
    columns = [k for k in WITHIN_K if k < cap] + [cap]
    lines += ["", f"Success within k {attempt}s (% of trials that succeeded using at most k; the value at k is "
              f"the same for any cap of at least k):", "",
              "| Scheme | " + " | ".join(f"k = {k}" for k in columns) + " |", "|---|" + "---|" * len(columns)]
    for name, v in schemes.items():
        lines.append(f"| {labels[name]} | " + " | ".join(_pct(v["success_within_k"][k - 1]) for k in columns) + " |")
    if statistics["pairs"]:
        lines += ["", "Every pair of schemes, trial by trial (both / only the first / only the second / neither; "
                  "the difference in success with its paired standard error; McNemar's exact p):", ""]
    for pair in statistics["pairs"]:
        lines.append(f"- {labels[pair['a']]} against {labels[pair['b']]}: {pair['both']} / {pair['only_a']} / "
                     f"{pair['only_b']} / {pair['neither']}; {100 * pair['difference']:+.0f} +- "
                     f"{100 * pair['difference_se']:.0f} points; {p_text(pair['mcnemar_p'])}")
    return lines


def markdown(result: dict) -> str:
    objects = result["objects"]
    head = "| Grasping scheme | " + " | ".join(f"obj. {i + 1}" for i in range(len(objects))) + " | TOT |"
    lines = [f"Grasping successes (% of {result['plan']['trials_per_object']} trials per object; threshold "
             f"{result['threshold']}, at most {result['max_attempts']} attempts)", "", head,
             "|" + "---|" * (len(objects) + 2)]
    for row in result["rows"]:
        cells = [_pct(row["per_object"][o]) for o in objects]
        lines.append(f"| {row['label']} | " + " | ".join(cells) + f" | **{_pct(row['total_success'])}** |")
    lines += ["", "| Grasping scheme | attempts per trial (mean / median / max) | gave up | wall time | "
              "vs baseline, trial by trial (both / only this / only baseline / neither; McNemar p) |",
              "|---|---|---|---|---|"]
    for row in result["rows"]:
        versus = row["vs_baseline"]
        paired_text = (f"{versus['both']} / {versus['only_this']} / {versus['only_baseline']} / {versus['neither']}; "
                       f"p = {versus['mcnemar_p']:.3f}" if versus else "")
        lines.append(f"| {row['label']} | {row['mean_attempts']:.2f} / {row['median_attempts']:.0f} / "
                     f"{row['max_attempts_used']} | {row['status_counts']['gave_up']} | "
                     f"{row['wall_seconds'] / 60:.1f} min | {paired_text} |")
    searches = [row for row in result["rows"] if row.get("vs_random")]
    if searches:
        lines += ["", "Cross-entropy search against random search with the same model, trial by trial "
                  "(both / only CEM / only random / neither; McNemar p):", ""]
        for row in searches:
            v = row["vs_random"]
            lines.append(f"- {row['label']}: {v['both']} / {v['only_this']} / {v['only_baseline']} / {v['neither']}; "
                         f"p = {v['mcnemar_p']:.3f}")
    if "statistics" in result:
        lines += [""] + statistics_lines(result, result["statistics"], attempt="attempt")
    lines += ["", "Objects: " + "; ".join(f"{i + 1}. {o}" for i, o in enumerate(objects)), ""]
    return "\n".join(lines)


def plot(result: dict, path: Path) -> None:
    # matplotlib, and its Agg backend for the whole process, only when a plot is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objects, rows = result["objects"], result["rows"]
    x = np.arange(len(objects) + 1)
    width = 0.8 / max(1, len(rows))
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * len(x)), 3.6))
    for k, row in enumerate(rows):
        values = [100 * (row["per_object"][o] or 0.0) for o in objects] + [100 * (row["total_success"] or 0.0)]
        ax.bar(x - 0.4 + (k + 0.5) * width, values, width, label=row["label"])
    ax.set_xticks(x, [f"obj. {i + 1}" for i in range(len(objects))] + ["TOT"])
    ax.set_ylabel("grasp success (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)

