"""studies/learning_curves.py and studies/ablations.py on tiny synthetic data (issue 15, items 4
and 6), and the report's sections for them."""

import json

import numpy as np
import pytest

from drake_grasp.dataset import Dataset
from studies import ablations, learning_curves, training_runs
from studies.reproduction import report
from training.config import load_config
from training.synthetic import write_synthetic_dataset

FAST = ["evaluate.jobs=1", "train.epochs=1"]  # in this process, one epoch: seconds


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=40, objects=10, seed=3,
                                   rgb_shape=(45, 80), depth_shape=(27, 32), gelsight_shape=(60, 80),
                                   trials_per_shard=20, invalid_fraction=0.0)


def test_subsets_are_whole_objects_nested_and_seeded():
    objects = [f"obj{k:02d}" for k in range(16)]
    fractions = (0.125, 0.25, 0.5, 1.0)
    kept = learning_curves.nested_objects(objects, fractions, seed=0, split=1, minimum=2)
    assert [len(kept[f]) for f in fractions] == [2, 4, 8, 16]
    for small, large in zip(fractions, fractions[1:]):
        assert set(kept[small]) < set(kept[large])
    assert kept == learning_curves.nested_objects(objects, fractions, seed=0, split=1, minimum=2)
    other = learning_curves.nested_objects(objects, fractions, seed=1, split=1, minimum=2)
    assert other[0.25] != kept[0.25]  # the seed picks the objects (1 in 1820 to coincide)
    assert learning_curves.nested_objects(objects[:5], (0.1,), seed=0, split=0, minimum=2)[0.1].__len__() == 2


@pytest.mark.parametrize("text", ["0", "1.5", "0.5,0.5", "a", ""])
def test_bad_fractions_are_refused(text):
    with pytest.raises(ValueError, match="--fractions"):
        learning_curves.parse_fractions(text)


def test_learning_curves_table_and_resume(data_dir, tmp_path, monkeypatch):
    config = load_config("tiny", FAST)
    kw = dict(data=data_dir, out=tmp_path, config=config, fractions=(0.5, 1.0),
              variants=("tactile", "indentation_svm", "depth_geometry"),
              splits=1)
    result = learning_curves.learning_curves(**kw)
    split = result["splits"][0]
    subsets = {s["fraction"]: s for s in result["subsets"]}
    assert set(subsets[0.5]["objects"]) < set(subsets[1.0]["objects"]) == set(split["train_objects"])
    assert not set(subsets[1.0]["objects"]) & set(split["test_objects"])
    assert subsets[1.0]["trials"] == split["train_trials"] > subsets[0.5]["trials"]
    ids = Dataset(data_dir).column("object_id")
    for run in result["runs"]:
        assert run["test_trials"] == split["test_trials"]  # every fraction on the split's full test set
    trained = json.loads((tmp_path / "split-0" / "fraction-0.5" / "tactile" / training_runs.RESULT).read_text())
    assert set(ids[trained["key"]["train_trials"]]) == set(subsets[0.5]["objects"])
    table = (tmp_path / "learning_curves.md").read_text()
    assert "| fraction | training objects | training trials | tactile | indentation_svm | depth_geometry |" in table
    assert f"| 0.5 | {len(subsets[0.5]['objects'])}.0 | {subsets[0.5]['trials']}.0 |" in table
    assert (tmp_path / "learning_curves.png").stat().st_size > 0
    assert json.loads((tmp_path / "learning_curves.json").read_text())["rows"] == result["rows"]

    def no_training(**_):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr(training_runs, "train", no_training)
    assert learning_curves.learning_curves(**kw)["rows"] == result["rows"]
    # A changed config is a different run: trained again, not reused.
    with pytest.raises(AssertionError, match="trained again"):
        learning_curves.learning_curves(**{**kw, "config": load_config("tiny", [*FAST, "train.lr=0.0005"])})


def test_whole_frame_config_crops_nothing(data_dir):
    store = Dataset(data_dir)
    shapes = ablations.frame_shapes(store, [0])
    assert shapes == {"rgb": (45, 80), "depth": (27, 32)}
    old = ablations.whole_frame_config(load_config("cpu"), shapes)
    assert old.data.rgb_crop_box == [0, 0, 45, 80] and old.data.depth_crop_box == [0, 0, 27, 32]
    assert (old.data.rgb.resize, old.data.rgb.crop, old.data.depth.crop) == (56, 56 - 8, 48)
    assert load_config("cpu").data.gelsight == old.data.gelsight


def test_ablations_table_without_coupled_data_says_so():
    result = {"data": "d", "coupled_data": None, "config": load_config("cpu").to_dict(), "splits": [{}, {}],
              "camera_rows": {"vision": {"preset": [0.6, 0.7], "whole_frame_48": [0.5, 0.5]}},
              "tactile_rows": {"tactile": {"independent": [0.8, 0.9], "coupled": []}}}
    text = ablations.markdown(result)
    assert "| vision | 65.0 +- 5.0 | 50.0 +- 0.0 |" in text
    assert "| tactile | 85.0 +- 5.0 |" in text and "Coupled: not run" in text


def test_report_embeds_the_sections_when_present(tmp_path):
    assert "studies/learning_curves.py --data" in "\n".join(report.learning_curves_section(tmp_path))
    assert "studies/ablations.py --data" in "\n".join(report.ablations_section(tmp_path))
    (tmp_path / "learning-curves").mkdir()
    (tmp_path / "learning-curves" / "learning_curves.md").write_text("| fraction | 1 |\n")
    (tmp_path / "learning-curves" / "learning_curves.png").write_bytes(np.zeros(4, np.uint8).tobytes())
    (tmp_path / "ablations").mkdir()
    (tmp_path / "ablations" / "ablations.md").write_text("| network | x |\n")
    curves = "\n".join(report.learning_curves_section(tmp_path))
    assert "| fraction | 1 |" in curves and "](learning-curves/learning_curves.png)" in curves
    assert "Not run" not in curves
    assert "| network | x |" in "\n".join(report.ablations_section(tmp_path))
