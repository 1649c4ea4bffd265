"""The README's Results section is generated from a study (studies/reproduction/summary.py) and
copied between two markers (studies/reproduction/readme.py)."""

import numpy as np
import pytest

from studies.reproduction import readme, summary


def _table1(correct: dict, objects, train_accuracy=None) -> dict:
    """A Table 1 result from rows' 0/1 correctness on the same test trials, with the comparisons
    training/table1.py draws (the paired bootstrap over `objects`)."""
    from training.table1_results import paired_comparisons

    labels = np.ones(len(objects), int)
    names = {"tactile": "Tactile (both)", "vision": "Vision only", "depth": "Depth",
             "vision_pose": "Vision + gripper pose", "chance": "Chance", "camera_truth": "Ceiling"}
    rows = [{"key": key, "method": names[key], "accuracy": float(np.mean(c)), "mean": float(np.mean(c)), "stderr": 0.0,
             "interval_95": [0.0, 1.0], "train_accuracy_per_split": [(train_accuracy or {}).get(key)]}
            for key, c in correct.items() if key != "camera_truth"]
    pooled = {"objects": list(objects), "labels": labels.tolist(),
              "predicted": {key: np.asarray(c, int).tolist() for key, c in correct.items()}}
    return {"rows": rows, "reference_rows": [{"key": "camera_truth", "method": "Ceiling"}],
            "comparisons": paired_comparisons(pooled, seed=0), "splits": [{}] * 5, "cross_validation": "kfold"}


def test_rows_against_chance_follow_the_paired_rule():
    """40 objects of 5 test trials; chance right on 3 of each object's 5. Tactile right on all 5
    (above); vision right on 1 (below); depth right on 3 (the same trials as chance: cannot tell);
    the ceiling on 4 of 5."""
    objects = np.repeat(np.arange(40), 5)
    pattern = {"tactile": [1, 1, 1, 1, 1], "vision": [0, 0, 0, 0, 1], "depth": [1, 1, 1, 0, 0],
               "vision_pose": [1, 1, 1, 0, 0], "chance": [1, 1, 1, 0, 0], "camera_truth": [1, 1, 1, 1, 0]}
    table1 = _table1({k: np.tile(v, 40) for k, v in pattern.items()}, objects,
                     train_accuracy={"vision": 0.95, "tactile": 0.9})
    split = summary.against_chance(table1)
    assert [key for key, _, _ in split["above"]] == ["tactile"]
    assert [key for key, _, _ in split["below"]] == ["vision"]
    assert [key for key, _, _ in split["cannot tell"]] == ["vision_pose", "depth"]
    text = "\n".join(summary.modality_sentences(table1))
    assert ("above, Tactile (both) 100.0; below, Vision only 20.0; cannot tell, Vision + gripper pose 60.0, "
            "Depth 60.0") in text
    assert "every touch row is above chance and no camera row is above chance (some are below it)" in text
    # A camera row below chance is a training failure, with its cause from its training accuracy.
    assert "Vision only (training accuracy 95.0, test 20.0: it fits its training objects" in text
    assert "over-fitting" in text
    assert "Vision only -60.0 [-60.0, -60.0], below" in text  # against the ceiling, trial by trial
    assert summary.modality_sentences({"rows": table1["rows"][:-1]}) == []  # no chance row: nothing said


def test_the_results_go_between_the_markers_and_nothing_else_changes(tmp_path):
    text = f"# title\n\n## Results\n\n{summary.BEGIN}\nold numbers\n{summary.END}\n\nWhat reproduces where.\n"
    new = readme.with_results(text, "new numbers\n")
    block = f"{summary.BEGIN}\n\nnew numbers\n\n{summary.END}"
    assert new == f"# title\n\n## Results\n\n{block}\n\nWhat reproduces where.\n"
    assert readme.with_results(new, "new numbers") == new  # idempotent
    with pytest.raises(ValueError, match="exactly one line"):
        readme.with_results("# no markers\n", "x")
    with pytest.raises(ValueError, match="found 2 and 1"):
        readme.with_results(text.replace(summary.END, summary.BEGIN + "\n" + summary.END), "x")


def test_the_command_refuses_a_study_without_results_and_leaves_the_readme(tmp_path, capsys):
    page = tmp_path / "README.md"
    page.write_text(f"{summary.BEGIN}\nkept\n{summary.END}\n")
    assert readme.main([str(tmp_path / "study"), "--readme", str(page)]) == 2
    assert "results.md: not found" in capsys.readouterr().err and "kept" in page.read_text()
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / summary.RESULTS).write_text("fresh\n")
    assert readme.main([str(tmp_path / "study"), "--readme", str(page)]) == 0
    assert page.read_text() == f"{summary.BEGIN}\n\nfresh\n\n{summary.END}\n"


def test_the_project_readme_has_one_generated_results_section():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "README.md").read_text()
    assert text.count(summary.BEGIN) == 1 and text.count(summary.END) == 1
    assert text.index("## Results") < text.index(summary.BEGIN) < text.index(summary.END)


def test_the_study_command_names_every_option_that_changes_its_results(tmp_path):
    from studies.reproduction.pipeline import StudyOptions, study_command
    from studies.reproduction.scales import get_scale
    from training.launch import TrainLauncher

    plain = study_command(StudyOptions(out=tmp_path, scale=get_scale("smoke"), workers=2))
    assert plain == f"drake-grasp study --scale smoke --out {tmp_path.name} --workers 2"  # no machine path
    changed = study_command(StudyOptions(out=tmp_path, scale=get_scale("smoke"), workers=2, train_config="cpu",
                                         train_overrides=("train.epochs=1",), gelsight_sensor="taxim-ball-4mm",
                                         train_launcher=TrainLauncher("torchrun", nproc_per_node=2)))
    assert changed == (f"drake-grasp study --scale smoke --out {tmp_path.name} --train-config cpu --set train.epochs=1 "
                       "--train-launcher torchrun --nproc-per-node 2 --gelsight-sensor taxim-ball-4mm --workers 2")


def test_the_commands_the_results_offer_name_the_study_folder_not_this_machines_path(tmp_path):
    """A study section not run in the folder says how to run it, naming the folder as the study
    command does (from its parent), so the README's generated block carries no machine path."""
    from studies.reproduction import report

    out = tmp_path / "runs" / "study-small"
    for command in (report.learning_curves_command(out), report.ablations_command(out)):
        assert str(tmp_path) not in command
        assert "--data study-small/collect --out study-small/" in command
    lines = report.ablations_section(out) + report.learning_curves_section(out)
    assert not any(str(tmp_path) in line for line in lines) and any("study-small/collect" in line for line in lines)
