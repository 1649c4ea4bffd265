"""`drake-grasp study` (docs/decisions.md, "The study end to end"): stage bookkeeping, scales,
the report's logic, and the whole pipeline end to end at the `smoke` scale (a few minutes)."""

import json
from pathlib import Path

import numpy as np
import pytest

from drake_grasp.cli import main
from drake_grasp.dataset import Dataset
from drake_grasp.selection.table2 import statistics
from drake_grasp.stats import VERDICT_RULE
from studies.reproduction import report
from studies.reproduction.digest import study_digest, unmeasured_digest
from studies.reproduction.figures import binned_success, success_within_plot
from studies.reproduction.pipeline import StudyOptions, estimate_seconds
from studies.reproduction.scales import get_scale, power_summary, resolve_object_ids
from studies.reproduction.stages import Stage, StaleStageError


def test_a_finished_stage_is_reused_and_not_run_again(tmp_path):
    calls = []
    stage = Stage(tmp_path, "collect", {"trials": 10})
    assert stage.status() == "new"
    stage.run(lambda folder: calls.append(folder) or {"n": 1}, log=lambda _: None)
    assert stage.status() == "done" and len(calls) == 1
    again = Stage(tmp_path, "collect", {"trials": 10})
    record = again.run(lambda folder: calls.append(folder), log=lambda _: None)
    assert len(calls) == 1 and record["result"] == {"n": 1}


def test_a_stage_made_from_other_inputs_is_an_error_naming_them(tmp_path):
    Stage(tmp_path, "table1", {"trials": 10, "config": "cpu"}).run(lambda f: None, log=lambda _: None)
    changed = Stage(tmp_path, "table1", {"trials": 10, "config": "gpu"})
    assert changed.status() == "stale"
    with pytest.raises(StaleStageError, match=r"config changed.*--redo table1"):
        changed.run(lambda f: pytest.fail("a stale stage must not run"), log=lambda _: None)
    changed.discard()
    assert changed.status() == "new"


def test_an_interrupted_stage_resumes_and_keeps_the_time_it_spent(tmp_path):
    stage = Stage(tmp_path, "table2", {"x": 1})

    def interrupted(folder):
        (folder / "partial").write_text("kept")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        stage.run(interrupted, log=lambda _: None)
    assert stage.status() == "resume" and stage.record()["seconds"] >= 0
    seen = []
    stage.run(lambda folder: seen.append((folder / "partial").read_text()), log=lambda _: None)
    assert seen == ["kept"] and stage.status() == "done"


def test_scales_and_object_selections():
    assert len(resolve_object_ids("train")) == 106 and len(resolve_object_ids("heldout")) == 12
    assert resolve_object_ids("train:6") == resolve_object_ids("train")[:6]
    with pytest.raises(ValueError, match="train:N"):
        resolve_object_ids("train:six")
    with pytest.raises(ValueError, match="--scale"):
        get_scale("huge")
    paper = get_scale("paper")
    assert paper.trials == 9269 and paper.trials_per_object == 10 and paper.max_attempts == 50


@pytest.mark.xfail(strict=True, reason="issue 15, blocked: at the rates measured 2026-12-24 (studies/reproduction/"
                   "pipeline.py) the small study, 848 grasps since issue 28 sized it by power, takes about 92 min on "
                   "2 cores, not 45; an XPASS means it fits again")
def test_the_small_scale_fits_its_budget_at_the_measured_rates():
    small = get_scale("small")
    seconds = estimate_seconds(small, "cpu", workers=2, cuda=False)
    assert all(value is not None for value in seconds.values())
    assert sum(seconds.values()) < 45 * 60


def test_table2_trials_cost_what_the_estimate_says_and_the_budget_leaves_none_for_them():
    """Issue 28: the old test added one trial per object to a study already over its budget, so it
    could not fail. What can: each Table 2 trial per held-out object adds the measured per-trial
    cost, and at the measured rates even one trial per object takes the study past 45 minutes, so
    no Table 2 size fits (the xfail above says the same of the scale as it is)."""
    small = get_scale("small")
    base = estimate_seconds(small, "cpu", workers=2, cuda=False)
    more = estimate_seconds(get_scale("small", trials_per_object=small.trials_per_object + 1), "cpu", workers=2,
                            cuda=False)
    assert more["table2"] > base["table2"] and {k: v for k, v in more.items() if k != "table2"} == {
        k: v for k, v in base.items() if k != "table2"}
    one = estimate_seconds(get_scale("small", trials_per_object=1), "cpu", workers=2, cuda=False)
    assert sum(one.values()) > 45 * 60


def test_the_study_simulates_the_gelsight_sensor_it_is_given_on_both_fingers(tmp_path, capsys):
    from drake_grasp.scenario import gelsight_sensors, load_scenario

    smoke = get_scale("smoke")
    assert StudyOptions(out=tmp_path, scale=smoke).scenario_yaml() == ""  # the defaults, as before
    calibrated = StudyOptions(out=tmp_path, scale=smoke, gelsight_sensor="taxim-ball-4mm")
    assert gelsight_sensors(load_scenario(data=calibrated.scenario_yaml())) == ["taxim-ball-4mm"] * 2
    # The scenario as `drake-grasp collect --scenario FILE` records the same choice: one dataset,
    # which either command resumes.
    from pydrake.common.yaml import yaml_dump_typed

    from drake_grasp.collection.runner import CollectionPlan
    from drake_grasp.scenario import Scenario

    choice = tmp_path / "calibrated.yaml"
    choice.write_text("gelsights:\n" + "".join(f"  {name}:\n    sensor: taxim-ball-4mm\n"
                                                 for name in Scenario().gelsights))
    by_hand = yaml_dump_typed(load_scenario(choice), schema=Scenario)
    plans = [CollectionPlan(object_ids=("train-000-cone-metal",), trials=1, scenario_yaml=text)
             for text in (calibrated.scenario_yaml(), by_hand)]
    assert plans[0].identity() == plans[1].identity()
    with pytest.raises(ValueError, match="unknown GelSight sensor 'no-such-sensor'"):
        StudyOptions(out=tmp_path, scale=smoke, gelsight_sensor="no-such-sensor")
    # The command refuses it before any work.
    assert main(["study", "--scale", "smoke", "--out", str(tmp_path / "s"), "--gelsight-sensor", "no-such-sensor"]) != 0
    assert "unknown GelSight sensor 'no-such-sensor'" in capsys.readouterr().err and not (tmp_path / "s").exists()


def test_binned_success_rates_and_errors():
    values = np.repeat(np.arange(6.0), 10)
    labels = (values >= 3).astype(float)
    centres, rates, errors, counts = binned_success(values, labels, bins=6)
    np.testing.assert_allclose(rates, [0, 0, 0, 1, 1, 1])
    np.testing.assert_allclose(errors, 0.0)
    assert counts.tolist() == [10] * 6 and np.all(np.diff(centres) > 0)


def _table1(tv, vision, se=0.01):
    rows = [{"key": "tactile_vision", "method": "Tactile + vision", "mean": tv, "stderr": se},
            {"key": "vision", "method": "Vision only", "mean": vision, "stderr": se}]
    return {"rows": rows, "splits": [0, 1, 2]}


def test_table1_section_sets_the_reference_rows_apart_from_the_papers():
    table1 = {**_table1(0.80, 0.70), "valid_trials": 300, "config": {"name": "cpu"}}
    for row in table1["rows"]:
        row["accuracy_per_split"] = [row["mean"]] * 3
    plain = report.table1_section(table1)
    table1["reference_rows"] = [{"key": "camera_truth", "method": "Camera-visible ground truth (ceiling)",
                                 "reference": True, "mean": 0.64, "stderr": 0.056,
                                 "accuracy_per_split": [0.75, 0.567, 0.60]}]
    lines = report.table1_section(table1)
    assert lines[:len(plain) - 1] == plain[:-1]  # the paper's rows as before
    assert ("| *Reference, not a sensor:* Camera-visible ground truth (ceiling) | - | 64.0 +- 5.6 | 75.0, 56.7, 60.0 "
            "| - |") in lines  # no training accuracy recorded in this table
    assert any("only touch perceives" in line for line in lines)


def test_the_discussion_judges_touch_against_the_paper_by_the_stated_rule():
    table2 = {"rows": [], "plan": {"trials_per_object": 10}, "objects": []}

    def touch_line(table1):
        return next(line for line in report.discussion(table1, table2, {}) if line.startswith("- **Table 1"))

    agrees = touch_line(_table1(0.80, 0.70))  # +10 (1.4) against +9 (1.0): 1 apart, tolerance 3.5
    assert "+10.0 points" in agrees and "**agrees**" in agrees and "cannot tell" not in agrees
    # This study's small run: +36.0 with a combined standard error of 5.5 against the paper's +9.0 is
    # the same direction at a different size, not agreement (27 points apart, tolerance 11.2).
    larger = touch_line(_table1(0.873, 0.513, se=0.039))
    assert "+36.0 points (standard error 5.5) against the paper's +9.0" in larger
    assert "**same direction, different size**" in larger and "two combined standard errors are 11.2" in larger
    unclear = touch_line(_table1(0.71, 0.70, se=0.05))
    assert "**agrees**" in unclear and "cannot tell the two networks apart" in unclear
    assert "**disagrees**" in touch_line(_table1(0.60, 0.70))
    assert VERDICT_RULE in "\n".join(report.discussion(_table1(0.80, 0.70), table2, {}))


def _scheme_trials(successes, attempts):
    return [{"object_id": "a", "trial": t, "success": bool(s), "attempts": k, "status": "lifted" if s else "gave_up"}
            for t, (s, k) in enumerate(zip(successes, attempts))]


def test_the_table2_section_says_how_often_the_cylinder_was_refitted():
    rows = [{"scheme": "baseline", "label": "Data collection", "per_object": {"a": 1.0}, "total_success": 1.0,
             "mean_attempts": 1.0, "median_attempts": 1.0, "max_attempts_used": 1, "status_counts": {"gave_up": 0},
             "wall_seconds": 60, "reobservation": {"reobservations": 0, "refits": 0, "trials_with_refit": 0,
                                                   "mean_refit_shift_m": None}},
            {"scheme": "tactile_vision", "label": "Tactile + vision", "per_object": {"a": 0.5}, "total_success": 0.5,
             "mean_attempts": 3.0, "median_attempts": 3.0, "max_attempts_used": 4, "status_counts": {"gave_up": 1},
             "wall_seconds": 60, "reobservation": {"reobservations": 8, "refits": 3, "trials_with_refit": 2,
                                                   "mean_refit_shift_m": 0.021}}]
    table2 = {"objects": ["a"], "plan": {"trials_per_object": 2}, "threshold": 0.9, "max_attempts": 5,
              "reobserve": True, "rows": rows}
    text = "\n".join(report.table2_section(table2))
    assert "Data collection: 0 of 0 in 0 trials; Tactile + vision: 3 of 8 in 2 trials, the fit moving 2.1 cm" in text
    assert "re-imaged" not in "\n".join(report.table2_section({**table2, "reobserve": False}))


def test_the_discussion_sets_each_table2_difference_against_the_papers():
    outcomes = {"baseline": _scheme_trials([1, 1, 0, 0], [1] * 4), "vision": _scheme_trials([0] * 4, [5] * 4),
                "tactile_vision": _scheme_trials([1, 1, 1, 0], [1, 2, 4, 5])}
    rows = [{"scheme": name, "label": name, "proposer": "random", "mean_attempts": 1.0} for name in outcomes]
    table2 = {"rows": rows, "plan": {"trials_per_object": 4}, "objects": ["a"], "max_attempts": 5}
    text = "\n".join(report.discussion(_table1(0.80, 0.70), table2, {}, statistics(outcomes, 5)))
    # touch + vision against data collection: +25 points, paired SE sqrt((1/4 - 1/16) / 4) = 21.7;
    # the paper's +51 with SE sqrt((0.94 * 0.06 + 0.43 * 0.57) / 120) = 5.01: 26 apart, tolerance
    # 2 sqrt(21.65^2 + 5.01^2) = 44.4.
    assert ("touch + vision against data collection**: +25.0 points (standard error 21.7) against the paper's "
            "+51.0 (standard error 5.0") in text
    assert "**agrees** (they differ by 26.0 points; two combined standard errors are 44.4)" in text
    # vision only against data collection: -50 against the paper's +37, the other sign.
    assert "vision only against data collection**: -50.0 points" in text and "+37.0" in text
    assert text.count("**disagrees**") == 1
    assert "4 paired trials detect a difference of 100 points or more" in text
    assert "touch + vision lifted 3 grasps and 3 of them held (100%)" in text


def test_the_regrasp_table_sets_each_regrasp_policy_against_the_random_search_trial_by_trial():
    outcomes = {"baseline": _scheme_trials([1, 0, 0, 0], [1] * 4),
                "tactile_vision": _scheme_trials([1, 1, 0, 0], [1, 3, 25, 25]),
                "regrasp_tactile_vision+regrasp": _scheme_trials([1, 1, 1, 0], [1, 2, 5, 5])}
    rows = [{"scheme": name, "label": label, "proposer": "random", "mean_attempts": 1.0, **extra}
            for name, label, extra in (("baseline", "Data collection", {}), ("tactile_vision", "Tactile + vision", {}),
                                       ("regrasp_tactile_vision+regrasp", "Regrasp: tactile + vision (regrasp policy)",
                                        {"policy": "regrasp", "regrasps": 4}))]
    table2 = {"rows": rows, "plan": {"trials_per_object": 4}, "objects": ["a"], "max_attempts": 25}
    lines = report.regrasp_section(table2, statistics(outcomes, 25))
    assert "after at most 4 regrasps" in lines[2]
    # 3 of 4 (Wilson 30-95%), 13 closures over 4 trials; against touch + vision +25 points with
    # one trial only it held (trial 2) and none only the other: paired SE sqrt((1/4 - 1/16) / 4);
    # against data collection +50, two discordant trials, SE sqrt((2/4 - 1/4) / 4).
    assert ("| Regrasp: tactile + vision (regrasp policy) | 75% (30-95%) | 3.2 | 2 / 1 / 0 / 1; +25 +- 22 points, "
            "p = 1.000 | 1 / 2 / 0 / 1; +50 +- 25 points, p = 0.500 |") in lines
    assert report.regrasp_section({**table2, "rows": rows[:2]}, statistics(outcomes, 25)) == []


def test_the_success_within_k_figure_draws_each_schemes_curve(tmp_path):
    outcomes = {"baseline": _scheme_trials([1, 0], [1, 1]), "tactile_vision": _scheme_trials([1, 1], [1, 3])}
    table2 = {"rows": [{"scheme": "baseline", "label": "Data collection"},
                       {"scheme": "tactile_vision", "label": "Tactile + vision"}], "max_attempts": 3}
    curves = success_within_plot(table2, statistics(outcomes, 3), tmp_path / "within.png")
    assert curves == {"baseline": [50.0, 50.0, 50.0], "tactile_vision": [50.0, 50.0, 100.0]}
    assert (tmp_path / "within.png").stat().st_size > 1000


def test_the_scales_state_what_their_table2_can_detect():
    small = get_scale("small")
    text = power_summary("small", len(resolve_object_ids(small.heldout)) * small.trials_per_object)
    assert text.startswith("The small scale's 36 paired Table 2 trials per comparison detect a difference in "
                           "success of 34 points or more") and "15 points needs 176 paired trials" in text
    assert "too few to detect any difference" in power_summary("smoke", 2)


def test_the_physics_paragraph_computes_what_the_surface_says_about_friction():
    from drake_grasp.objects import catalog

    default = report.friction_cues()
    assert "drawn" not in default and "independently" in default and "106 training objects" in default
    assert "tells more about mu than chance" in default
    coupled = report.friction_cues([o for o in catalog(0, 1.0) if o.split == "train"], coupling=1.0)
    assert "+1.00 with the gel's texture amplitude and +1.00 with the visual roughness" in coupled
    assert "order the objects by mu exactly" in coupled and "coupling 1" in coupled
    table2 = {"rows": [], "plan": {"trials_per_object": 10}, "objects": []}
    assert default in "\n".join(report.discussion(_table1(0.80, 0.70), table2, {}))


@pytest.mark.slow
def test_the_smoke_study_runs_end_to_end_resumes_and_refuses_stale_stages(tmp_path, capsys):
    out = tmp_path / "study"
    args = ["study", "--scale", "smoke", "--out", str(out), "--no-progress", "--workers", "2"]
    assert main(args) == 0
    text = (out / "report.md").read_text()
    table1 = json.loads((out / "table1" / "table1.json").read_text())
    for row in table1["rows"]:  # every Table 1 row of the run, beside the paper's number where it has one
        paper = report.PAPER_TABLE1.get(row["key"])
        assert f"| {row['method']} | {f'{paper[0]:.1f}' if paper else '-'}" in text
    assert [row["key"] for row in table1["rows"]] == ["tactile_vision", "vision", "indentation_svm", "depth_geometry",
                                                      "chance"]
    assert "Paired comparisons on the same test trials" in text  # the verdicts' rule and table (issue 28)
    table2 = json.loads((out / "table2" / "table2.json").read_text())
    # Every model under its calibrated probability and under the paper's plain sigmoid (issue 28).
    assert [row["label"] for row in table2["rows"]] == [
        "Data collection", "Vision only", "Vision only, plain sigmoid (the paper's rule)", "Tactile + vision",
        "Tactile + vision, plain sigmoid (the paper's rule)"]
    assert "- **Table 2 under both rules, Vision only**: calibrated sigmoid(logit / T)" in text
    for row in table2["rows"]:
        assert f"| {row['label']} |" in text
    for name in ("gelsight_objects", "chronology", "objects_sheet", "table1", "table2", "success_vs_force",
                 "success_vs_height"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
        assert f"figures/{name}.png" in text
    results = (out / "results.md").read_text()  # the README's Results section, from the same numbers
    for row in table1["rows"]:  # pooled accuracy with its object-bootstrap interval (issue 28)
        paper = report.PAPER_TABLE1.get(row["key"])
        low, high = row["interval_95"]
        assert f"| {row['method']} | {f'{paper[0]:.1f} +- {paper[1]:.1f}' if paper else '-'} | " \
               f"{100 * row['accuracy']:.1f} [{100 * low:.1f}, {100 * high:.1f}] |" in results
    assert "--scale smoke" in results and "Not run for this study: `python studies/learning_curves.py" in results
    capsys.readouterr()
    # What the smoke study decides is pinned: a change of code that claims to change no result
    # (a refactoring) must leave every stage's digest as it is (studies/reproduction/digest.py).
    problem = unmeasured_digest(study_digest(out), Path(__file__).parent / "golden" / "smoke_digest.json")
    assert problem is None, problem

    collected = (out / "collect" / "stage.json").read_text()
    assert main(args) == 0  # everything reused: nothing recomputed
    assert capsys.readouterr().out.count(": reused") == 5
    assert main(args + ["--redo", "table2"]) == 0  # only table2 and figures run again
    log = capsys.readouterr().out
    assert log.count(": reused") == 3 and "stage table2: discarded" in log
    assert (out / "collect" / "stage.json").read_text() == collected

    assert main(args + ["--set", "train.epochs=1"]) == 2  # other training inputs: an error, not a rerun
    assert "--redo table1" in capsys.readouterr().err

    # Regrasping on (issue 32): the regrasp trials pair with the collection's, three regrasp models
    # train, and Table 2 gains their policy's rows; the collection and Table 1 are reused.
    assert main(args + ["--regrasp"]) == 2  # Table 2's inputs change: an error naming the stage to redo
    assert "--redo table2" in capsys.readouterr().err
    assert main(args + ["--regrasp", "--redo", "table2"]) == 0
    log = capsys.readouterr().out
    assert log.count(": reused") == 3 and "[2/7] regrasp_collect" in log
    regrasp = Dataset(out / "regrasp_collect")
    assert len(regrasp) == 12 and regrasp.has("regrasp_adjustment")
    table2 = json.loads((out / "table2" / "table2.json").read_text())
    regrasp_rows = [row for row in table2["rows"] if row["policy"] == "regrasp"]
    assert [row["label"] for row in regrasp_rows][::2] == [
        "Regrasp: tactile + vision (regrasp policy)", "Regrasp: tactile (regrasp policy)",
        "Regrasp: vision (regrasp policy)"]
    assert all(row["max_attempts_used"] <= get_scale("smoke").regrasps + 1 for row in regrasp_rows)
    text = (out / "report.md").read_text()
    assert "## Regrasping: the regrasp policy on the held-out objects" in text
    assert "| Regrasp: tactile + vision (regrasp policy) |" in text
    assert "--regrasp --workers 2" in text  # the command that reruns it names it
