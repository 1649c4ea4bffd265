"""The README's Results section is generated from a study (studies/reproduction/summary.py) and
copied between two markers (studies/reproduction/readme.py)."""

import pytest

from studies.reproduction import readme, summary


def _row(key, method, mean, stderr):
    return {"key": key, "method": method, "mean": mean, "stderr": stderr}


def test_rows_above_chance_follow_the_stated_rule():
    table1 = {"rows": [_row("tactile", "Tactile (both)", 0.82, 0.04),  # +22 against 2 x 4.7: above
                       _row("vision", "Vision only", 0.53, 0.056),  # below chance: not above
                       _row("depth", "Depth", 0.70, 0.03),  # +10 against 2 x 3.9 = 7.8: above
                       _row("vision_pose", "Vision + gripper pose", 0.66, 0.03),  # +6 < 7.8: not above
                       _row("chance", "Chance", 0.60, 0.025)]}
    split = summary.against_chance(table1)
    assert [key for key, _, _ in split["above"]] == ["tactile", "depth"]
    assert [key for key, _, _ in split["not_above"]] == ["vision", "vision_pose"]
    text = "\n".join(summary.modality_sentences(table1))
    assert "above, Tactile (both) 82.0, Depth 70.0; not above, Vision only 53.0, Vision + gripper pose 66.0" in text
    assert "every touch row is above chance and some camera rows are above chance and some not" in text
    table1["rows"][2] = _row("depth", "Depth", 0.62, 0.03)
    assert "no camera row is above chance" in "\n".join(summary.modality_sentences(table1))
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
    assert plain == f"drake-grasp study --scale smoke --out {tmp_path} --workers 2"
    changed = study_command(StudyOptions(out=tmp_path, scale=get_scale("smoke"), workers=2, train_config="cpu",
                                         train_overrides=("train.epochs=1",), gelsight_sensor="taxim-ball-4mm",
                                         train_launcher=TrainLauncher("torchrun", nproc_per_node=2)))
    assert changed == (f"drake-grasp study --scale smoke --out {tmp_path} --train-config cpu --set train.epochs=1 "
                       "--train-launcher torchrun --nproc-per-node 2 --gelsight-sensor taxim-ball-4mm --workers 2")
