"""report.md: the study's Table 1 and Table 2 beside the paper's, its figures, its timings, and a
discussion whose comparisons are computed from the run, each judged against the paper's by one
stated rule (drake_grasp/stats.py, `compare_with_paper`; the physics paragraph says what each
sensor can see in this simulation, which holds whatever the numbers are, and how far the surface
gives friction away within a material, computed from the catalog)."""

import json
import math
import time
from pathlib import Path

from drake_grasp import storage
from drake_grasp.collection.planner import XY_SIGMA_M
from drake_grasp.objects import PROPERTY_COUPLING, catalog, property_correlations
from drake_grasp.selection.table2 import p_text as _p
from drake_grasp.selection.table2 import read_statistics, statistics_lines
from drake_grasp.stats import (
    ABOVE,
    BELOW,
    VERDICT_RULE,
    binomial_difference_se,
    compare_with_paper,
    detectable_difference,
)
from training.config import FRONT_CROP_CPU
from training.table1_markdown import (
    accuracy_text,
    calibration_markdown,
    comparisons_markdown,
    split_description,
    train_accuracy_text,
)

# Calandra et al. 2017, Table 1 (test accuracy %, mean +- standard error over 3 splits).
PAPER_TABLE1 = {"tactile_vision": (77.8, 0.3), "vision": (68.8, 1.0), "vision_pose": (68.8, 1.3),
                "depth": (73.2, 0.7), "tactile": (75.6, 0.8), "tactile_left": (75.3, 1.4),
                "tactile_right": (73.8, 1.7), "indentation_svm": (72.7, 0.8), "chance": (61.8, 1.9)}
# Table 2 (grasp success %, 10 trials per object, objects 1-12, total).
PAPER_TABLE2 = {"baseline": ([0, 60, 10, 100, 10, 30, 20, 50, 30, 30, 80, 100], 43),
                "vision": ([10, 100, 50, 100, 90, 100, 100, 80, 70, 80, 80, 100], 80),
                "tactile_vision": ([60, 100, 100, 100, 70, 100, 100, 100, 100, 100, 100, 100], 94)}
PAPER_TABLE2_TRIALS = 120  # per scheme: 10 on each of the 12 objects
PAPER_GRASPS = 9269


def _read(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _pct(value, digits=1) -> str:
    return "n/a" if value is None else f"{100 * value:.{digits}f}"


def table1_section(table1: dict) -> list:
    lines = ["## Table 1: grasp-outcome prediction on held-out objects", "",
             f"Test accuracy (%) over {split_description(table1)}: over the pooled test trials with its 95% interval "
             f"from a bootstrap over the test objects, and per split; the training accuracy (mean over the splits, "
             f"on the trials each network was fitted on) beside it, so under- and over-fitting show. "
             f"{table1['valid_trials']} valid trials (the paper: {PAPER_GRASPS:,} grasps); training config "
             f"`{table1['config']['name']}`.", "",
             "| Method | paper | this run [95% interval] | per split | training accuracy |", "|---|---|---|---|---|"]
    for row in table1["rows"]:
        paper = PAPER_TABLE1.get(row["key"])
        paper_text = f"{paper[0]:.1f} +- {paper[1]:.1f}" if paper else "-"
        splits = ", ".join(f"{100 * a:.1f}" for a in row["accuracy_per_split"])
        lines.append(f"| {row['method']} | {paper_text} | {accuracy_text(row)} | {splits} | "
                     f"{train_accuracy_text(row)} |")
    reference = table1.get("reference_rows", [])
    for row in reference:  # vision's ceiling (training/ceiling.py): simulator truth, no paper value
        splits = ", ".join(f"{100 * a:.1f}" for a in row["accuracy_per_split"])
        lines.append(f"| *Reference, not a sensor:* {row['method']} | - | {accuracy_text(row)} | {splits} | "
                     f"{train_accuracy_text(row)} |")
    if reference:
        lines += ["", "The reference rows read the simulator's truth, not an image (a random forest on the gripper's "
                  "offset, height and angle relative to the object, its size and material; `training/ceiling.py`): "
                  "a camera row near the first has recovered about what a camera could tell of the grasp, one "
                  "well below it has not, and the second row's gain over the first is what the grip force, which "
                  "only touch perceives, adds to that."]
    lines += comparisons_markdown(table1)
    calibration = calibration_markdown(table1)
    if calibration:  # the paper reports no calibration: these are this run's only
        lines += calibration + ["", "A temperature changes no prediction's side of 0.5, so the accuracies above are "
                                "those of the calibrated networks too (docs/decisions.md, \"Calibrated probabilities "
                                "(issue 15)\")."]
    return lines + [""]


def table2_section(table2: dict, statistics: dict | None = None) -> list:
    """statistics: table2.read_statistics's (none: the table alone)."""
    objects = table2["objects"]
    trials = table2["plan"]["trials_per_object"]
    lines = [f"## Table 2: grasping {len(objects)} held-out objects with the model in the loop", "",
             f"Grasp success (% of {trials} trial{'s' if trials > 1 else ''} per object), threshold "
             f"{table2['threshold']}, at most {table2['max_attempts']} closures per trial. Our held-out objects "
             "are generated (listed below), not the paper's household objects, so only the rows and the "
             "totals compare; columns match by position only.", "",
             "| Scheme | " + " | ".join(f"obj. {i + 1}" for i in range(len(objects))) + " | TOT | paper TOT |",
             "|" + "---|" * (len(objects) + 3)]
    for row in table2["rows"]:
        cells = [_pct(row["per_object"][o], 0) for o in objects]
        paper = PAPER_TABLE2.get(_variant(row))
        lines.append(f"| {row['label']} | " + " | ".join(cells) + f" | **{_pct(row['total_success'], 0)}** | "
                     f"{paper[1] if paper else '-'} |")
    lines += ["", "| Scheme | closures per trial (mean / median / max) | gave up | wall time | vs data collection, "
              "trial by trial (both / only this / only baseline / neither; McNemar p) |", "|---|---|---|---|---|"]
    for row in table2["rows"]:
        v = row.get("vs_baseline")
        paired = f"{v['both']} / {v['only_this']} / {v['only_baseline']} / {v['neither']}; {_p(v['mcnemar_p'])}" \
            if v else ""
        lines.append(f"| {row['label']} | {row['mean_attempts']:.1f} / {row['median_attempts']:.0f} / "
                     f"{row['max_attempts_used']} | {row['status_counts']['gave_up']} | "
                     f"{row['wall_seconds'] / 60:.1f} min | {paired} |")
    sentence = reobservation_sentence(table2)
    if sentence:
        lines += ["", sentence]
    if statistics:
        lines += ["", "Statistics (`drake_grasp/stats.py`):", ""] + statistics_lines(table2, statistics)
    lines += ["", "Held-out objects: " + "; ".join(f"{i + 1}. {o}" for i, o in enumerate(objects)), "",
              "Paper, per object (obj. 1-12): " + "; ".join(
                  f"{name}: {', '.join(map(str, values))}" for name, (values, _) in PAPER_TABLE2.items()), ""]
    return lines


def reobservation_sentence(table2: dict) -> str:
    """How often the schemes re-fitted the cylinder after re-imaging the scene between closures
    (docs/decisions.md, "Re-observing the object between closures"); "" for a table that did not
    re-observe or recorded nothing of it."""
    counts = [(row["label"], row["reobservation"]) for row in table2["rows"] if row.get("reobservation")]
    if not table2.get("reobserve") or not counts:
        return ""
    parts = [f"{name}: {r['refits']} of {r['reobservations']} in {r['trials_with_refit']} trials"
             + (f", the fit moving {100 * r['mean_refit_shift_m']:.1f} cm on average" if r["refits"] else "")
             for name, r in counts]
    return ("After every rejected closure the scene was re-imaged with the arm at rest, and the cylinder re-fitted "
            f"when its centre had moved more than the proposals' {100 * XY_SIGMA_M:.0f} cm spread "
            "(re-fits of re-images: " + "; ".join(parts) + ").")


def _rule(row: dict) -> str:
    """A Table 2 row's probability rule (runner.Scheme.probability; calibrated before it existed)."""
    return row.get("probability", "calibrated")


def both_rules_sentences(table2: dict, statistics: dict) -> list:
    """Per model: its Table 2 success under the calibrated probability and under the plain sigmoid
    (the paper's rule), how many grasps each lifted and how many trials ran to the cap, and the
    trial-by-trial difference: whether a scheme that rarely lifts is held back by its model or by
    its calibration (issue 28)."""
    rows = {(_variant(r), r["proposer"], _rule(r)): r for r in table2["rows"]}
    lines = []
    for (variant, proposer, rule), raw in rows.items():
        calibrated = rows.get((variant, proposer, "calibrated"))
        if rule != "raw" or calibrated is None:
            continue
        rates = {name: statistics["schemes"][row["scheme"]] for name, row in (("calibrated", calibrated), ("raw", raw))}
        pair = _pair(statistics, raw["scheme"], calibrated["scheme"])
        said = (f"; plain minus calibrated {100 * pair['difference']:+.0f} +- {100 * pair['difference_se']:.0f} "
                f"points trial by trial, McNemar's exact {_p(pair['mcnemar_p'])}" if pair else "")
        cap = table2["max_attempts"]
        lines.append(f"- **Table 2 under both rules, {calibrated['label']}**: calibrated sigmoid(logit / T) "
                     f"{_pct(rates['calibrated']['success_rate'], 0)}% ({rates['calibrated']['lifted']} lifted, "
                     f"{calibrated['status_counts']['gave_up']} trials ran to the cap of {cap}); the paper's plain "
                     f"sigmoid {_pct(rates['raw']['success_rate'], 0)}% ({rates['raw']['lifted']} lifted, "
                     f"{raw['status_counts']['gave_up']} to the cap){said}.")
    return lines


def regrasp_section(table2: dict, statistics: dict) -> list:
    """The regrasp table (issue 32): each regrasp model's policy on Table 2's held-out placements,
    its success and closures per trial, and, trial by trial, against the paper's random-search
    tactile + vision scheme and data collection under the same probability rule. Empty when
    Table 2 ran no regrasp policy."""
    rows = [r for r in table2["rows"] if r.get("policy") == "regrasp"]
    if not rows:
        return []
    select = {(_variant(r), _rule(r)): r for r in table2["rows"]
              if r.get("policy", "select") == "select" and r["proposer"] == "random"}
    lines = ["## Regrasping: the regrasp policy on the held-out objects", "",
             f"Each regrasp model rates the grasp at Tb and, below the threshold, the adjustments of it in the "
             f"gripper frame, closes again on the one it rates best and lifts after at most "
             f"{rows[0].get('regrasps')} regrasps (`drake_grasp/selection/regrasp_policy.py`); its first grasp is the "
             f"random search's, so every row is paired trial by trial with Table 2's (both / only this / only the "
             f"other / neither; the difference with its paired standard error; McNemar's exact p).", "",
             "| Regrasp policy | success (Wilson 95%) | closures per trial | against touch + vision, random search, "
             "the same probability rule | against data collection |", "|---|---|---|---|---|"]
    for row in rows:
        mine = statistics["schemes"][row["scheme"]]
        cells = []
        for other in (select.get(("tactile_vision", _rule(row))), select.get(("baseline", "calibrated"))):
            pair = other and _pair(statistics, row["scheme"], other["scheme"])
            cells.append(f"{pair['both']} / {pair['only_a']} / {pair['only_b']} / {pair['neither']}; "
                         f"{100 * pair['difference']:+.0f} +- {100 * pair['difference_se']:.0f} points, "
                         f"{_p(pair['mcnemar_p'])}" if pair else "-")
        lines.append(f"| {row['label']} | "
                     f"{_pct(mine['success_rate'], 0)}% ({100 * mine['wilson_95'][0]:.0f}-"
                     f"{100 * mine['wilson_95'][1]:.0f}%) | {mine['mean_closures']:.1f} | {cells[0]} | {cells[1]} |")
    n = statistics["schemes"][rows[0]["scheme"]]["trials"]
    detectable = detectable_difference(n)
    lines += ["", f"{n} paired trials per comparison detect a difference of {100 * detectable:.0f} points or more "
              f"with 80% power." if detectable is not None else f"{n} paired trials detect no difference.", ""]
    return lines


def _variant(row: dict) -> str:
    """baseline, or the network's variant (a table2 scheme folder is variant[+proposer][-k])."""
    return row["scheme"].partition("+")[0].partition("-")[0]


def _row(table: dict, key: str, field: str = "key") -> dict | None:
    return next((r for r in table["rows"] if r.get(field) == key), None)


def _against_paper(ours: float, ours_se: float, paper: float, paper_se: float, paper_basis: str) -> str:
    """'+36.0 points (standard error 5.5) against the paper's +9.0 (standard error 1.0, ...): **<verdict>**
    (...)': our difference and the paper's, in points, judged by stats.compare_with_paper."""
    c = compare_with_paper(ours, ours_se, paper, paper_se)
    return (f"{ours:+.1f} points (standard error {ours_se:.1f}) against the paper's {paper:+.1f} (standard error "
            f"{paper_se:.1f}, {paper_basis}): **{c.verdict}** (they differ by {c.gap:.1f} points; two combined "
            f"standard errors are {c.tolerance:.1f})")


def _zero(value: float, se: float, what: str) -> str:
    return (f"; ours is within two standard errors of zero, so this run cannot tell {what} apart"
            if abs(value) <= 2 * se else "")


def _pair(statistics: dict, a: str, b: str) -> dict | None:
    """The trial-by-trial comparison of scheme folders a and b, as a - b."""
    for pair in statistics["pairs"]:
        if (pair["a"], pair["b"]) == (a, b):
            return pair
        if (pair["a"], pair["b"]) == (b, a):
            return {**pair, "a": a, "b": b, "only_a": pair["only_b"], "only_b": pair["only_a"],
                    "difference": -pair["difference"]}
    return None


def _table1_pair(table1: dict, a: str, b: str) -> dict | None:
    return next((c for c in table1.get("comparisons", []) if (c["a"], c["b"]) == (a, b)), None)


def _paired_words(verdict: str) -> str:
    return {ABOVE: "above", BELOW: "below"}.get(verdict, "not distinguishable from")


def discussion(table1: dict, table2: dict, dataset: dict, statistics: dict | None = None) -> list:
    lines = ["## Discussion", "",
             f"Each difference below is set against the paper's by one rule (`drake_grasp/stats.py`, "
             f"`compare_with_paper`): {VERDICT_RULE}.", ""]
    tv, vision = _row(table1, "tactile_vision"), _row(table1, "vision")
    tactile, svm, chance = _row(table1, "tactile"), _row(table1, "indentation_svm"), _row(table1, "chance")
    if tv and vision:
        paper = PAPER_TABLE1["tactile_vision"][0] - PAPER_TABLE1["vision"][0]
        paper_se = math.hypot(PAPER_TABLE1["tactile_vision"][1], PAPER_TABLE1["vision"][1])
        basis = "its Table 1 standard errors combined"
        paired = _table1_pair(table1, "tactile_vision", "vision")
        if paired is not None:  # the same test trials, the bootstrap over objects (issue 28)
            gain, noise = 100 * paired["difference"], 100 * paired["se"]
            low, high = (100 * v for v in paired["interval"])
            lines.append(f"- **Table 1, touch + vision against vision only**, paired on the same test trials: "
                         f"{_against_paper(gain, noise, paper, paper_se, basis)}; the paired 95% interval of the "
                         f"difference is [{low:+.1f}, {high:+.1f}], so touch + vision is "
                         f"{_paired_words(paired['verdict'])} vision only in this run.")
        else:
            gain = 100 * (tv["mean"] - vision["mean"])
            noise = 100 * math.hypot(tv["stderr"], vision["stderr"])
            lines.append(f"- **Table 1, touch + vision against vision only**: "
                         f"{_against_paper(gain, noise, paper, paper_se, basis)}"
                         f"{_zero(gain, noise, 'the two networks')}.")
    if tactile and vision:
        paired = _table1_pair(table1, "tactile", "vision")
        said = (f"; paired, {100 * paired['difference']:+.1f} points [{100 * paired['interval'][0]:+.1f}, "
                f"{100 * paired['interval'][1]:+.1f}]: touch alone is {_paired_words(paired['verdict'])} vision alone"
                if paired else "")
        lines.append(f"- **Touch alone against vision alone**: {100 * tactile.get('accuracy', tactile['mean']):.1f}% "
                     f"against {100 * vision.get('accuracy', vision['mean']):.1f}% (the paper: 75.6% against 68.8%)"
                     f"{said}.")
    if svm and chance:
        lines.append(f"- **Hand-made indentation features** (the linear SVM): "
                     f"{100 * svm.get('accuracy', svm['mean']):.1f}% against chance "
                     f"{100 * chance.get('accuracy', chance['mean']):.1f}% (the paper: 72.7% against 61.8%). "
                     f"Our chance row is the majority-class rate of the test objects; the collected success rate is "
                     f"{_pct(dataset.get('success_rate'))}%.")
    schemes = {_variant(r): r for r in table2["rows"] if r["proposer"] == "random" and _rule(r) == "calibrated"}
    base, tv2, vis2 = (schemes.get(k) for k in ("baseline", "tactile_vision", "vision"))
    if base and tv2 and vis2 and statistics:
        n = table2["plan"]["trials_per_object"] * len(table2["objects"])
        rates = {key: statistics["schemes"][row["scheme"]] for key, row in
                 (("baseline", base), ("vision", vis2), ("tactile_vision", tv2))}

        def rate(key):
            v = rates[key]
            return f"{_pct(v['success_rate'], 0)}% ({100 * v['wilson_95'][0]:.0f}-{100 * v['wilson_95'][1]:.0f}%)"

        def held(key, name):
            v = rates[key]
            return (f"{name} lifted {v['lifted']} grasps and {v['lifted_held']} of them held "
                    f"({_pct(v['precision'], 0)}%)" if v["lifted"] else f"{name} lifted none")

        detectable = detectable_difference(n)
        power = (f"{n} paired trials detect a difference of {100 * detectable:.0f} points or more with 80% power"
                 if detectable is not None else f"{n} paired trials detect no difference with 80% power")
        lines.append(f"- **Table 2**: data collection {rate('baseline')}, vision only {rate('vision')}, touch + "
                     f"vision {rate('tactile_vision')} (Wilson 95% intervals; the paper: 43%, 80%, 94%) over {n} "
                     f"trials per scheme; {power} (the scale's line above). {held('vision', 'Vision only')}; "
                     f"{held('tactile_vision', 'touch + vision')}. The models needed {vis2['mean_attempts']:.1f} "
                     f"(vision) and {tv2['mean_attempts']:.1f} (touch + vision) closures per trial on average; the "
                     f"paper reports 2 or 3 in most trials.")
        basis = f"from its {PAPER_TABLE2_TRIALS} trials per scheme as independent binomial trials"
        for title, a, b in (("touch + vision against data collection", tv2, base),
                            ("vision only against data collection", vis2, base),
                            ("touch + vision against vision only", tv2, vis2)):
            pair = _pair(statistics, a["scheme"], b["scheme"])
            if pair is None:
                continue
            ours, ours_se = 100 * pair["difference"], 100 * pair["difference_se"]
            p_a, p_b = (PAPER_TABLE2[_variant(row)][1] / 100 for row in (a, b))
            paper, paper_se = 100 * (p_a - p_b), 100 * binomial_difference_se(p_a, p_b, PAPER_TABLE2_TRIALS)
            lines.append(f"- **Table 2, {title}**: {_against_paper(ours, ours_se, paper, paper_se, basis)}; "
                         f"McNemar's exact {_p(pair['mcnemar_p'])}{_zero(ours, ours_se, 'the two schemes')}.")
    if statistics:
        lines += both_rules_sentences(table2, statistics)
    lines += ["", PHYSICS.format(front_px=FRONT_CROP_CPU, friction_cues=friction_cues()), ""]
    return lines


def friction_cues(objects=None, coupling: float = PROPERTY_COUPLING) -> str:
    """What the surface says about mu within a material, computed from the catalog's training
    objects (the study's; or `objects`, drawn at `coupling`), in words for PHYSICS."""
    objects = [o for o in catalog() if o.split == "train"] if objects is None else objects
    r = property_correlations(objects)
    names = {"texture_amplitude": "the relief of the gel's imprint", "roughness": "the gloss"}
    cues = [prop for prop in names if r[prop] is not None and abs(r[prop]) > 2 * r["chance_sd"][prop]]
    spread = max(sd for sd in r["chance_sd"].values() if sd is not None)
    how = "independently" if coupling == 0 else f"with coupling {coupling:g} (1 = one shared finish)"
    if not cues:
        verdict = ("so within a material neither the imprint's relief nor the gloss tells more about mu than "
                   "chance (within twice its spread)")
    else:
        exact = min(abs(r[prop]) for prop in cues) > 0.99
        verdict = (f"so within a material {' and '.join(names[prop] for prop in cues)} "
                   + ("order the objects by mu exactly" if exact else
                      "partly give mu away (beyond twice the chance spread)"))
    return (f"The catalog draws each object's friction, micro-texture and gloss {how} within its material "
            f"(`PROPERTY_COUPLING`, `drake_grasp/objects/catalog.py`): over the {r['objects']} training objects, "
            f"friction's rank correlation within a material is {_signed(r['texture_amplitude'])} with the gel's "
            f"texture amplitude and {_signed(r['roughness'])} with the visual roughness (Spearman, pooled within "
            f"{r['materials']} materials; independent draws of this many give about +-{spread:.2f}), {verdict}")


def _signed(value) -> str:
    return "n/a" if value is None else f"{value:+.2f}"


PHYSICS = """**What touch sees that the camera cannot, in this simulation.** Whether a lifted object stays
in the gripper is decided here by Coulomb friction at the two gel contacts (SAP, regularised
friction) against the object's weight and the torque it exerts about the contact patch when the
grasp is off its centre of mass. The GelSight images are rendered from Drake's hydroelastic
pressure field on each gel, so at Tb they show exactly the quantities that decide this: whether
each gel touches at all (an empty or one-finger grasp is a blank image), where the patch lies on
the 24 x 18 mm pad and how large it is (how far the grasp is from the object's middle, how much
of the face carries load), how hard it presses (the grip force F, which the camera cannot see),
and the relief of the material's micro-texture. The front camera sees the scene at 640 x 360 (the
Kinect's 1920 x 1080 at a third), cropped to a 0.25 m window about the grasp and resized to the
training resolution
(docs/hardware.md, "Front cameras"): the gripper's position against the object's outline, not
contact, not force. Friction coefficients and masses come from the object's material (in
`drake_grasp/objects/materials.py`) and neither sensor sees mu or the mass directly, which bounds
what either can predict. {friction_cues}. What the simulation leaves out and the real study had: no
marker or shear field on the gel (incipient slip is invisible to our touch as well), no lighting
changes, no torn gels beyond the modelled replacements, and objects that are generated primitives
rather than household things. Differences from the paper's numbers come first from dataset size
(the `small` scale has a few percent of the paper's grasps, so the networks are data-starved and
the per-split spread is large) and from the training budget (the cpu preset's ResNet-18 at
{front_px} px for the cameras and 48 px for the gels instead of 224-pixel ResNet-50s); they are not
tuned away."""


def duration(seconds, unknown: str = "-") -> str:
    """Minutes below 1.5 h, hours above: the study's stages span seconds to days."""
    if seconds is None:
        return unknown
    return f"{seconds / 60:.1f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


SWEEP_DIR = "input-size-sweep"  # studies/input_size_sweep.py --out <study>/input-size-sweep


def sweep_section(out: Path) -> list:
    """The front-camera input-size sweep that chose the cpu preset's size, when it was run here."""
    lines = ["## Front-camera input size", ""]
    table = out / SWEEP_DIR / "sweep.md"
    if table.is_file():
        lines += ["Measured on this study's collection by `studies/input_size_sweep.py` (its docstring "
                  "states the rule that picks the size):", "", table.read_text().strip(), ""]
    else:
        lines += [f"Not run for this study: `python studies/input_size_sweep.py --data {in_study(out)}/collect "
                  f"--out {in_study(out)}/{SWEEP_DIR} --sizes 64,96,128 --variants vision,depth --splits 2`, then "
                  f"`drake-grasp study ... --redo figures`, puts it here.", ""]
    return lines


LEARNING_CURVES_DIR = "learning-curves"  # studies/learning_curves.py --out <study>/learning-curves
ABLATIONS_DIR = "ablations"  # studies/ablations.py --out <study>/ablations


def not_run(command: str) -> str:
    """What a report says in place of a study that was not run in its folder."""
    return f"Not run for this study: `{command}`, then `drake-grasp study ... --redo figures`, puts it here."


def in_study(out: Path) -> str:
    """The study folder as its commands name it: by its name, run from its parent (as
    pipeline.study_command), not by this machine's path to it."""
    return Path(out).name


def learning_curves_command(out: Path) -> str:
    study = in_study(out)
    return f"python studies/learning_curves.py --data {study}/collect --out {study}/{LEARNING_CURVES_DIR}"


def ablations_command(out: Path) -> str:
    study = in_study(out)
    return f"python studies/ablations.py --data {study}/collect --out {study}/{ABLATIONS_DIR} [--coupled-data DIR]"


def learning_curves_section(out: Path) -> list:
    """Accuracy against training-set size (issue 15, item 4), when it was run here."""
    lines = ["## Learning curves", ""]
    folder = out / LEARNING_CURVES_DIR
    if (folder / "learning_curves.md").is_file():
        lines += ["Measured on this study's collection by `studies/learning_curves.py` (its docstring says how "
                  "the nested training subsets are drawn):", "", (folder / "learning_curves.md").read_text().strip(),
                  ""]
        if (folder / "learning_curves.png").is_file():
            lines += [f"![learning curves]({LEARNING_CURVES_DIR}/learning_curves.png)", ""]
    else:
        lines += [not_run(learning_curves_command(out)), ""]
    return lines


def ablations_section(out: Path) -> list:
    """The camera-input and property-coupling ablations (issue 15, item 6), when they were run here."""
    lines = ["## Ablations", ""]
    table = out / ABLATIONS_DIR / "ablations.md"
    if table.is_file():
        lines += ["Measured by `studies/ablations.py` (its docstring says what each row changes):", "",
                  table.read_text().strip(), ""]
    else:
        lines += [not_run(ablations_command(out)), ""]
    return lines


GELSIGHT_CALIBRATION_DIR = "gelsight-calibration"  # studies/gelsight_calibration.py --out <study>/gelsight-calibration


def gelsight_calibration_section(out: Path) -> list:
    """The calibrated GelSight against the hand-set one on real presses (issue 20), when the user
    ran the comparison on their copy of the presses (the project does not ship them)."""
    lines = ["## GelSight calibrated to real presses", ""]
    folder = out / GELSIGHT_CALIBRATION_DIR
    if (folder / "calibration.md").is_file():
        lines += [(folder / "calibration.md").read_text().strip(), ""]
        if (folder / "calibration.png").is_file():
            lines += ["Real, calibrated and hand-set difference images of held-out presses at one scale, with "
                      "their radial profiles (data: ObjectFolder / Taxim, CC BY 4.0):", "",
                      f"![GelSight calibration]({GELSIGHT_CALIBRATION_DIR}/calibration.png)", ""]
    else:
        lines += ["Not run for this study (it needs real presses, which the project does not ship: "
                  "docs/contact-model.md, \"Calibrated sensor\"): `python studies/gelsight_calibration.py --presses "
                  f"dataPack.npz --out {in_study(out)}/{GELSIGHT_CALIBRATION_DIR}` (it fits the sensor and checks "
                  f"every held-out rule), then `drake-grasp study ... --redo figures`, puts it here.", ""]
    return lines


GELSIGHT_MARKERS_DIR = "gelsight-markers"  # studies/gelsight_marker_drag.py --out <study>/gelsight-markers


def gelsight_markers_section(out: Path) -> list:
    """The marker field of a drag (issue 30; beyond the paper, whose gels had no markers)."""
    lines = ["## GelSight markers under a drag", ""]
    folder = out / GELSIGHT_MARKERS_DIR
    if not (folder / "markers.md").is_file():
        return lines + [not_run(f"python studies/gelsight_marker_drag.py --out {in_study(out)}/{GELSIGHT_MARKERS_DIR}"),
                        ""]
    lines += [(folder / "markers.md").read_text().strip(), ""]
    if (folder / "markers.png").is_file():
        lines += ["A ball dragged across the gel: the markers displaced by the shear (raw image, and its change "
                  "against the frame with the markers at rest), and the forces against the drag "
                  "(docs/gelsight_markers.md):", "", f"![GelSight markers]({GELSIGHT_MARKERS_DIR}/markers.png)", ""]
    return lines


def slip_section(out: Path) -> list:
    """How often the collection's failed lifts slipped before the fall (studies/slip_before_fall.py),
    when its trials recorded slip."""
    from drake_grasp.dataset import Dataset, DatasetError
    from studies import slip_before_fall

    try:
        dataset = Dataset(out / "collect")
    except DatasetError:
        return []
    lines = ["## Slip before the fall", ""]
    if not len(dataset) or not slip_before_fall.recorded(dataset):
        return lines + ["Not recorded: this collection predates the slip indicator (drake_grasp/slip.py).", ""]
    return lines + slip_before_fall.lines(slip_before_fall.summarise_dataset(dataset)) + [""]


def read_results(out: Path, context: dict) -> tuple:
    """(table1, table2, Table 2's statistics, the collection's summary) of the study in `out`:
    None for a table not written, {} for a collection not finished."""
    table1 = _read(out / "table1" / "table1.json")
    table2 = _read(out / "table2" / "table2.json")
    statistics = read_statistics(table2, out / "table2") if table2 else None
    dataset = (context["stages"].get("collect") or {}).get("result") or {}
    return table1, table2, statistics, dataset


def write_report(out, context: dict) -> Path:
    out = Path(out)
    table1, table2, statistics, dataset = read_results(out, context)
    stages = context["stages"]
    scale, machine = context["scale"], context["machine"]
    command = context.get("command") or f"drake-grasp study --scale {scale['name']} --out {in_study(out)}"
    lines = [f"# drake_grasp study, scale `{scale['name']}`", "",
             f"Command: `{command}`; written {time.strftime('%Y-%m-%d %H:%M')} by the code at commit "
             f"{machine.get('commit', 'unknown')} on {machine['cpus']} CPUs ({machine['platform']}"
             f"{', GPU ' + machine['gpu'] if machine.get('gpu') else ', no GPU'}), {context['workers']} workers.", "",
             f"Scale: {scale['summary']}." + (f" {context['table2_power']}." if context.get("table2_power") else ""),
             "",
             f"Dataset: {dataset.get('trials', '?')} trials, {dataset.get('valid', '?')} valid, success rate "
             f"{_pct(dataset.get('success_rate'))}%, invalid: {dataset.get('invalid_reasons', {})}, gel replacements "
             f"{dataset.get('gel_replacements', {})}.", "",
             "| stage | time (measured, all runs of the stage) | estimated at the start |", "|---|---|---|"]
    for name, record in stages.items():
        seconds = record["seconds"] if record else None
        lines.append(f"| {name} | {duration(seconds)}{'' if record and record.get('finished') else ' (unfinished)'} "
                     f"| {duration(context['estimate_s'].get(name))} |")
    lines.append("")
    if table1:
        lines += table1_section(table1)
    if table2:
        lines += table2_section(table2, statistics) + regrasp_section(table2, statistics)
    lines += ["## Figures", "",
              "GelSight images of different training objects at Tb, and their change from Ta (the paper's Figure 2):",
              "", "![GelSight images](figures/gelsight_objects.png)", "",
              "One trial's chronology, Ta / Tb / Tc, front camera and both sensors (Figure 4):", "",
              "![chronology](figures/chronology.png)", "",
              "What the gel makes of curvature and of edges: smooth and edged probes pressed with "
              "10 N, each as the raw image, its change from the no-contact frame (x2) and the pressure map "
              "(a 2 mm ball at 10 N presses the 3 mm gel down to its acrylic backing):", "",
              "![GelSight panel](figures/gelsight_panel.png)", "",
              "What the camera networks read: the front RGB and depth at Ta and Tb after the crop about "
              "the grasp and the resize, for two successful and two failed trials:", "",
              "![network inputs](figures/network_inputs.png)", "", "The objects:", "",
              "![objects](figures/objects_sheet.png)", "",
              "Table 1 and Table 2 as bar plots:", "", "![Table 1](figures/table1.png)", "",
              "![Table 2](figures/table2.png)", "",
              "Success within k closures, the share of trials that succeeded using at most k, each scheme:", "",
              "![success within k](figures/success_within_k.png)", "",
              *(["Reliability of Table 1's networks on the test objects (success rate against predicted "
                 "probability per bin, before and after the calibration temperature; the diagonal is a "
                 "calibrated model, the dashed line the lift threshold):", "",
                 "![reliability](figures/reliability.png)", ""]
                if (out / "figures" / "reliability.png").is_file() else []),
              "Grasp success in the collected data against grip force and height:",
              "", "![force](figures/success_vs_force.png) ![height](figures/success_vs_height.png)", ""]
    lines += slip_section(out)
    lines += sweep_section(out)
    lines += learning_curves_section(out)
    lines += ablations_section(out)
    lines += gelsight_calibration_section(out)
    lines += gelsight_markers_section(out)
    if table1 and table2:
        lines += discussion(table1, table2, dataset, statistics)
    path = out / "report.md"
    storage.write_text(path, "\n".join(lines) + "\n")
    return path
