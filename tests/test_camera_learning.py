"""A camera network learns what the camera shows (issue 28): on a synthetic task whose one cue is
where the object sits in the window cropped about the grasp (training/synthetic.py,
front_cue="centring"; success: the grasp within 1 cm of the object's centre, failure: 3-5 cm
beside it), the cpu preset's vision network (frozen ImageNet trunk read at stride 16, its map's
grid kept) reaches high accuracy on held-out objects within its step budget, and keeps the step
its held-out loss was lowest at. When the window itself is moved across the jaw by up to 4 cm in
every trial, training and test alike, the cue is gone and the same network does not learn it.
Measured when written: 0.89 and 0.70 (the success rate, what a blind guess reaches, is 0.6;
studies/position_cue.py prints these beside the other readers)."""

import numpy as np
import pytest

from drake_grasp.dataset import Dataset
from training.config import load_config
from training.splits import object_folds
from training.synthetic import write_synthetic_dataset
from training.train import train

STEPS, SELECT_EVERY = 1500, 50
HIGH, ERASED = 0.8, 0.75


def _centring_data(directory, jitter_m):
    return write_synthetic_dataset(directory, trials=400, objects=16, seed=3, rgb_shape=(90, 160),
                                   depth_shape=(53, 64), gelsight_shape=(30, 40), trials_per_shard=100,
                                   invalid_fraction=0.0, front_cue="centring", window_jitter_m=jitter_m)


def _vision_run(data, out):
    store = Dataset(data)
    trials = np.flatnonzero(store.column("valid"))
    split = object_folds(trials, store.column("object_id"), folds=4, seed=0)[0]
    config = load_config("cpu", ["data.rgb.resize=96", "data.rgb.crop=96", "data.rgb.max_shift=0",
                                 "data.rgb.flip=false", "data.num_workers=0", "data.resize_cache=false",
                                 "model.spatial_grid=6",
                                 f"train.steps={STEPS}", f"train.select_every={SELECT_EVERY}"])
    return train(data_dir=data, variant="vision", out_dir=out, config=config, train_trials=split.train_trials,
                 test_trials=split.test_trials, progress=False)


@pytest.fixture(scope="module")
def centred(tmp_path_factory):
    directory = tmp_path_factory.mktemp("centring")
    return _vision_run(_centring_data(directory / "data", 0.0), directory / "run")


def test_a_camera_network_learns_where_the_object_sits(centred):
    assert centred["test_accuracy"] >= HIGH
    assert centred["steps"] == STEPS


def test_model_selection_keeps_the_lowest_held_out_loss(centred):
    history = centred["history"]
    assert [h["step"] for h in history] == list(range(SELECT_EVERY, STEPS + 1, SELECT_EVERY))
    assert all({"loss", "heldout_loss", "heldout_accuracy", "train_accuracy_running"} <= h.keys() for h in history)
    best = min(history, key=lambda h: h["heldout_loss"])
    assert centred["kept_step"] == best["step"]


def test_a_window_moved_as_far_as_the_cue_erases_it(tmp_path):
    erased = _vision_run(_centring_data(tmp_path / "data", 0.04), tmp_path / "run")
    assert erased["test_accuracy"] < ERASED
