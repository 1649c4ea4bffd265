"""TensorBoard event files beside metrics.json, read back with TensorBoard's own reader; training
without TensorBoard (the calibration error they report: tests/test_calibration.py)."""

import json

import numpy as np
import pytest

from drake_grasp.dataset import Dataset
from training import tensorboard_log
from training.config import load_config
from training.dataset import valid_trials
from training.synthetic import write_synthetic_dataset
from training.train import METRICS, train


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=24, objects=4, seed=5,
                                   rgb_shape=(45, 80), depth_shape=(27, 32), gelsight_shape=(60, 80),
                                   trials_per_shard=12, invalid_fraction=0.0)


def _train(data_dir, out_dir, epochs=3):
    trials = valid_trials(Dataset(data_dir))
    config = load_config("tiny-trained", [f"train.epochs={epochs}", "train.eval_every_epoch=true"])
    return train(data_dir=data_dir, variant="tactile_left", out_dir=out_dir, config=config,
                 train_trials=trials[:16], test_trials=trials[16:], progress=False)


def test_every_epoch_scalar_of_metrics_json_is_in_the_event_files(data_dir, tmp_path):
    pytest.importorskip("tensorboard")
    metrics = _train(data_dir, tmp_path)
    scalars = tensorboard_log.read_scalars(tmp_path)
    for tag, key in tensorboard_log.EPOCH_SCALARS:
        expected = [(epoch["epoch"], epoch[key]) for epoch in metrics["epochs"]]
        assert [step for step, _ in scalars[tag]] == [1, 2, 3], tag
        np.testing.assert_allclose([value for _, value in scalars[tag]], [v for _, v in expected], rtol=1e-6,
                                   err_msg=tag)
    # The learning rate drops tenfold halfway, as the schedule says.
    rates = [value for _, value in scalars["learning_rate"]]
    assert rates[0] == pytest.approx(1e-4) and rates[-1] == pytest.approx(1e-5)
    assert scalars["final/test_accuracy"] == [(3, pytest.approx(metrics["test_accuracy"]))]
    assert scalars["final/test_calibration_error"][0][1] == pytest.approx(metrics["test_calibration_error"])

    # A rerun into the same folder replaces the curves instead of drawing over them.
    _train(data_dir, tmp_path, epochs=1)
    assert len(list(tmp_path.glob(tensorboard_log.EVENT_FILE_PATTERN))) == 1
    assert [step for step, _ in tensorboard_log.read_scalars(tmp_path)["loss/train"]] == [1]


def test_training_without_tensorboard_says_so_once_and_writes_metrics_only(data_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(tensorboard_log, "summary_writer_class", lambda: None)
    monkeypatch.setattr(tensorboard_log, "_notice_given", False)
    for name in ("a", "b"):
        _train(data_dir, tmp_path / name, epochs=1)
    assert capsys.readouterr().err.count("tensorboard is not installed") == 1
    assert not list(tmp_path.rglob(tensorboard_log.EVENT_FILE_PATTERN))
    assert json.loads((tmp_path / "a" / METRICS).read_text())["epochs"][0]["test_calibration_error"] >= 0
