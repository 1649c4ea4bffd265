"""table1.md, and the pieces of it the study's report and summary print: the rows' accuracies, the
paired comparisons with the ceiling's power, and the networks' calibration."""

import numpy as np

from drake_grasp.stats import ABOVE, PAIRED_RULE, UNDECIDED


def accuracy_text(row: dict) -> str:
    """'71.2 [64.0, 78.1]': the pooled accuracy with its 95% interval; 'mean +- se' over the splits
    for a table written before issue 28, which has no interval."""
    if "interval_95" not in row:
        return f"{100 * row['mean']:.1f} +- {100 * row['stderr']:.1f}"
    low, high = row["interval_95"]
    return f"{100 * row['accuracy']:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def train_accuracy_text(row: dict) -> str:
    values = [v for v in row.get("train_accuracy_per_split", []) if v is not None]
    return f"{100 * np.mean(values):.1f}" if values else "-"


def split_description(result: dict) -> str:
    """'5-fold object-wise cross-validation (every object tested once)' or '3 random object-wise splits'."""
    n = len(result["splits"])
    if result.get("cross_validation", "random") == "kfold":
        return f"{n}-fold object-wise cross-validation (every training object tested once)"
    return f"{n} random object-wise split{'s' if n > 1 else ''}"


def markdown(result: dict) -> str:
    lines = [f"Test accuracy over {split_description(result)}, {result['valid_trials']} valid trials, config "
             f"`{result['config']['name']}`: over the pooled test trials with its 95% interval from a bootstrap "
             f"over the test objects, and per split as mean +- standard error (the paper's form); training "
             f"accuracy (mean over the splits, in evaluation mode on the trials each was fitted on) beside it.", "",
             "| Method | Test acc. (%) [95% interval] | per split (%) | Train acc. (%) |", "|---|---|---|---|"]
    rows = result["rows"] + result.get("reference_rows", [])
    for row in rows:
        name = f"*Reference:* {row['method']}" if row.get("reference") else row["method"]
        lines.append(f"| {name} | {accuracy_text(row)} | {100 * row['mean']:.1f} +- {100 * row['stderr']:.1f} | "
                     f"{train_accuracy_text(row)} |")
    if result.get("reference_rows"):
        lines += ["", result["reference_note"]]
    lines += comparisons_markdown(result)
    lines += calibration_markdown(result)
    for variant, names in result.get("not_run", {}).items():
        lines.append(f"\nNot run: {variant} (reads {', '.join(names)}, which this dataset does not record).")
    return "\n".join(lines) + "\n"


def method_names(result: dict) -> dict:
    return {row["key"]: row["method"] for row in result["rows"] + result.get("reference_rows", [])}


def comparisons_markdown(result: dict) -> list:
    """The paired comparisons and the ceiling's power, as table1.md and the report give them."""
    if not result.get("comparisons"):
        return []
    names = method_names(result)
    lines = ["", f"Paired comparisons on the same test trials (`drake_grasp/stats.py`): {PAIRED_RULE}. McNemar's "
             f"exact p treats the trials as independent and is given for reference only.", "",
             "| A | B | A - B (points) [95% interval] | bootstrap p | A only / B only right | McNemar p | verdict |",
             "|---|---|---|---|---|---|---|"]
    for c in result["comparisons"]:
        low, high = c["interval"]
        verdict = "cannot tell" if c["verdict"] == UNDECIDED else f"A {c['verdict']} B"
        lines.append(f"| {names[c['a']]} | {names[c['b']]} | {100 * c['difference']:+.1f} [{100 * low:+.1f}, "
                     f"{100 * high:+.1f}] | {c['p']:.3f} | {c['only_a']} / {c['only_b']} | {c['mcnemar_p']:.3f} | "
                     f"{verdict} |")
    sentence = power_sentence(result)
    return lines + (["", sentence] if sentence else [])


def power_sentence(result: dict) -> str:
    """What the ceiling's margin over chance needs to be detected, from this run's numbers."""
    power = result.get("power")
    if not power:
        return ""
    margin = 100 * power["margin"]
    if power["trials_needed"] is None:
        return (f"The ceiling is {margin:+.1f} points from chance here: no number of grasps detects a margin that "
                f"this run does not show.")
    return (f"The ceiling's margin over chance, {margin:+.1f} points with a bootstrap standard error of "
            f"{100 * power['se']:.1f} over {power['trials']} test trials, needs about {power['trials_needed']:,} "
            f"test trials (valid grasps) to be detected by the paired rule with {100 * power['power']:.0f}% power "
            f"(stats.trials_needed: the standard error falling as one over the root of the trials); this run "
            f"{'detects it' if power['verdict'] == ABOVE else 'does not detect it'}.")


def _share(record: dict) -> str:
    """'12.0% (9/75), 88.9% succeed' for a pooled `confident` record."""
    if not record["trials"]:
        return "-"
    text = f"{100 * record['share']:.1f}% ({record['count']}/{record['trials']})"
    return text + (f", {100 * record['precision']:.0f}% succeed" if record["precision"] is not None else "")


def calibration_markdown(result: dict) -> list:
    """The networks' calibration: ECE before and after the temperature, and how the lift
    threshold fares on the test objects before and after."""
    rows = [row for row in result["rows"] if "calibration" in row]
    if not rows:
        return []
    first = rows[0]["calibration"]
    threshold = first["confident_after"]["threshold"]
    fitted = ("T fitted per split on training objects held out of the fit" if first["method"] == "temperature"
              else "here T = 1: train.calibration is none, so before and after are the same")
    lines = ["", f"Calibration on the test objects: expected calibration error ({first['bins']} equal-width bins "
             f"of p, %, mean +- standard error over the splits) of the plain sigmoid and of sigmoid(logit / T), "
             f"{fitted}; and how many test grasps reach p >= {threshold} (the loop's lift) and how many of "
             f"those succeed, pooled over the splits.", "",
             f"| Method | T per split | ECE before | ECE after | p >= {threshold} before | p >= {threshold} after |",
             "|---|---|---|---|---|---|"]
    for row in rows:
        c = row["calibration"]
        temperatures = ", ".join(f"{t:.2f}" for t in c["temperature_per_split"])
        lines.append(f"| {row['method']} | {temperatures} | {100 * c['ece_before']:.1f} +- "
                     f"{100 * c['ece_before_stderr']:.1f} | {100 * c['ece_after']:.1f} +- "
                     f"{100 * c['ece_after_stderr']:.1f} | {_share(c['confident_before'])} | "
                     f"{_share(c['confident_after'])} |")
    return lines
