"""Training through torchrun (training/launch.py): `drake-grasp train` in two gloo processes on CPU
against one, the study's launcher, and its job file as data."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from drake_grasp.dataset import Dataset
from training.config import load_config
from training.dataset import valid_trials
from training.launch import JOB_FILE, TrainLauncher, job_from_data, job_to_data, launch
from training.synthetic import write_synthetic_dataset
from training.train import CHECKPOINT, METRICS

# 2 processes against 1 at the same seed must agree within the run-to-run noise: one seed
# reproduces bit for bit on one machine, so the noise is the seed-to-seed spread of this run
# (tactile + vision, tiny config, 96 synthetic trials of 8 objects, split 0: 24 test trials).
# Measured 2026-12-22 with `nice -n 10 python benchmarks/bench_torchrun_accuracy.py --seeds 3`:
# 1 process 1.000 / 1.000 / 1.000, 2 processes 0.958 / 1.000 / 1.000 (train.seed 0, 1, 2), a
# standard deviation of 0.017 over the six runs and at most one test trial (0.042) apart. The
# bound: 2.4 test trials (the task saturates, so this mainly catches a broken distributed run).
ALLOWED_DIFFERENCE = 0.1


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    # As benchmarks/bench_torchrun_accuracy.py writes it.
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=96, objects=8, seed=5,
                                   rgb_shape=(45, 80), depth_shape=(27, 32), gelsight_shape=(60, 80),
                                   invalid_fraction=0.0)


def _train_command(data_dir, out):
    return ["-m", "drake_grasp.cli", "train", "--data", str(data_dir), "--model", "tactile_vision", "--out", str(out),
            "--config", "tiny-trained", "--quiet", "--set", "train.seed=0"]


def test_train_in_two_gloo_processes_through_torchrun_scores_as_one_process(data_dir, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    one, two = tmp_path / "one", tmp_path / "two"
    subprocess.run([sys.executable, *_train_command(data_dir, one)], check=True, capture_output=True, env=env,
                   timeout=1800)
    done = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node=2",
                           *_train_command(data_dir, two)], capture_output=True, text=True, env=env, timeout=1800)
    assert done.returncode == 0, done.stderr[-2000:]
    single, double = (json.loads((out / METRICS).read_text()) for out in (one, two))
    assert single["world_size"] == 1 and double["world_size"] == 2
    # Each rank took its share of every epoch (up to a batch per rank dropped at its end).
    assert abs(double["epochs"][0]["samples"] - single["epochs"][0]["samples"]) < 2 * 8
    assert abs(double["test_accuracy"] - single["test_accuracy"]) <= ALLOWED_DIFFERENCE, (
        single["test_accuracy"], double["test_accuracy"])


def test_the_launcher_trains_a_job_in_n_processes_from_a_job_file_of_data(data_dir, tmp_path):
    store = Dataset(data_dir)
    trials = valid_trials(store)
    config = load_config("tiny-trained", ["train.epochs=1", "data.resize_cache=false"])
    job = dict(data_dir=str(data_dir), variant="tactile_left", out_dir=str(tmp_path / "run"), config=config,
               train_trials=trials[:60], test_trials=trials[60:], seed=3, cache=None,
               extra={"split": {"split": 0}, "config_dict": config.to_dict()})
    metrics = launch(job, TrainLauncher("torchrun", nproc_per_node=2), progress=False)
    assert metrics["world_size"] == 2 and "test_accuracy" in metrics
    assert (tmp_path / "run" / CHECKPOINT).is_file()
    data = json.loads((tmp_path / "run" / JOB_FILE).read_text())  # JSON: nothing in it runs
    back = job_from_data(data)
    assert back["config"] == config and back["seed"] == 3
    np.testing.assert_array_equal(back["train_trials"], trials[:60])
    assert job_to_data(back) == data


def test_bad_launcher_settings_are_refused():
    with pytest.raises(ValueError, match="--train-launcher"):
        TrainLauncher("mpirun")
    with pytest.raises(ValueError, match="--nproc-per-node"):
        TrainLauncher("torchrun", nproc_per_node=0)
    assert TrainLauncher("local", nproc_per_node=4).world_size == 1
