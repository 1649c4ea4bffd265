"""Training, checkpoints, evaluation and the `train` / `table1` commands, on tiny synthetic data."""

import argparse
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from drake_grasp.commands.train import register_table1, register_train
from drake_grasp.dataset import Dataset
from training.config import load_config, threads_per_job
from training.dataset import valid_trials
from training.epochs import recalibrate_batchnorm
from training.evaluate import evaluate_trials, mean_and_stderr
from training.synthetic import write_synthetic_dataset
from training.train import CHECKPOINT, METRICS, load_checkpoint, train


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=36, objects=6, seed=3,
                                   rgb_shape=(45, 80), depth_shape=(27, 32), gelsight_shape=(60, 80),
                                   trials_per_shard=12, invalid_fraction=0.0)


def _cli(argv):
    parser = argparse.ArgumentParser(prog="drake-grasp")
    subparsers = parser.add_subparsers(dest="command", required=True)
    register_train(subparsers)
    register_table1(subparsers)
    args = parser.parse_args(argv)
    return args.func(args)


def test_the_fusion_model_overfits_a_handful_of_trials(data_dir, tmp_path):
    trials = valid_trials(Dataset(data_dir))[:8]
    # Every trial in the fit (no objects held out for the calibration temperature).
    config = load_config("tiny-trained", ["train.epochs=40", "train.lr=3e-4", "train.batch_size=8",
                                          "train.calibration=none"])
    metrics = train(data_dir=data_dir, variant="tactile_vision", out_dir=tmp_path, config=config,
                    train_trials=trials, progress=False)
    last = metrics["epochs"][-5:]
    assert all(epoch["train_accuracy_running"] == 1.0 for epoch in last)  # training accuracy 100%
    assert last[-1]["loss"] < 0.05
    # The saved model gets them right in evaluation mode too (centre crops, BatchNorm statistics
    # re-estimated after training).
    model, _, _ = load_checkpoint(tmp_path / CHECKPOINT)
    result = evaluate_trials(model, "tactile_vision", data_dir, trials, config, torch.device("cpu"))
    assert result["accuracy"] == 1.0


class _DictNet(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.conv, self.norm = torch.nn.Conv2d(3, 4, 3), torch.nn.BatchNorm2d(4)

    def forward(self, batch):
        return self.norm(self.conv(batch["x"]))


def test_batchnorm_recalibration_gives_the_training_data_statistics():
    torch.manual_seed(0)
    net = _DictNet().eval()
    batches = [{"x": torch.randn(8, 3, 6, 6) * 3 + 1} for _ in range(4)]
    recalibrate_batchnorm(net, batches, torch.device("cpu"), max_batches=10)
    with torch.no_grad():
        features = torch.cat([net.conv(b["x"]) for b in batches])  # (32, 4, 4, 4)
    np.testing.assert_allclose(net.norm.running_mean, features.mean(dim=(0, 2, 3)), rtol=1e-4, atol=1e-5)
    assert net.norm.momentum == 0.1 and not net.training  # restored


def test_a_checkpoint_reloads_with_its_config_and_predictions(data_dir, tmp_path):
    trials = valid_trials(Dataset(data_dir))
    config = load_config("tiny-trained", ["train.epochs=1", "model.pose_hidden=8"])
    metrics = train(data_dir=data_dir, variant="vision_pose", out_dir=tmp_path, config=config,
                    train_trials=trials[:16], test_trials=trials[16:], seed=5, progress=False)
    written = json.loads((tmp_path / METRICS).read_text())
    assert written["test_accuracy"] == metrics["test_accuracy"] and len(written["epochs"]) == 1
    model, loaded_config, checkpoint = load_checkpoint(tmp_path / CHECKPOINT)
    assert loaded_config == config and checkpoint["seed"] == 5 and checkpoint["variant"] == "vision_pose"
    # The given trials: those the weights were fitted on, and an object's held out for the temperature.
    assert sorted(checkpoint["train_trials"] + checkpoint["calibration_trials"]) == trials[:16].tolist()
    assert checkpoint["temperature"] == metrics["temperature"]
    again = evaluate_trials(model, "vision_pose", data_dir, trials[16:], loaded_config, torch.device("cpu"),
                            temperature=checkpoint["temperature"])
    assert again["trial_indices"] == metrics["test_predictions"]["trial_indices"]
    np.testing.assert_allclose(again["logits"], metrics["test_predictions"]["logits"], atol=1e-6)
    np.testing.assert_allclose(again["probabilities"], metrics["test_predictions"]["probabilities"], atol=1e-6)


def _weights(run_dir):
    return load_checkpoint(run_dir / CHECKPOINT)[2]["model"]


def _results(metrics):
    """What a run computed, without its timings."""
    timing = ("seconds", "samples_per_s", "train_seconds", "test_seconds")
    return {key: ([{k: v for k, v in epoch.items() if k not in timing} for epoch in value] if key == "epochs"
                  else value) for key, value in metrics.items() if key not in timing}


def test_training_is_bit_reproducible_from_its_seed_whatever_the_workers(data_dir, tmp_path):
    """One config and seed on one machine: identical weights and metrics, with 0 or 2 loader
    workers, whatever torch's global generator holds, which training leaves untouched."""
    trials = valid_trials(Dataset(data_dir))
    config = load_config("tiny-trained", ["train.epochs=1"])
    runs = {}
    for name, workers, global_seed in (("a", 0, 1), ("b", 0, 2), ("workers", 2, 3)):
        torch.manual_seed(global_seed)
        before = torch.get_rng_state()
        runs[name] = train(data_dir=data_dir, variant="tactile_left", out_dir=tmp_path / name,
                           config=load_config("tiny-trained", ["train.epochs=1", f"data.num_workers={workers}"]),
                           train_trials=trials[:12], test_trials=trials[12:18], progress=False)
        assert torch.equal(torch.get_rng_state(), before)
    reference = _weights(tmp_path / "a")
    for name in ("b", "workers"):
        weights = _weights(tmp_path / name)
        assert all(torch.equal(reference[key], weights[key]) for key in reference), name
    assert _results(runs["a"]) == _results(runs["b"])
    assert runs["a"]["epochs"][0]["loss"] == runs["workers"]["epochs"][0]["loss"]
    assert runs["a"]["test_predictions"] == runs["workers"]["test_predictions"]
    # Where it ran is recorded, and the process's own settings are back.
    machine = runs["a"]["machine"]
    assert machine["threads"] == config.train.threads == 1 and machine["torch"] == torch.__version__
    assert machine["deterministic_algorithms"] is True and machine["cpu"]
    assert not torch.are_deterministic_algorithms_enabled()


def test_the_thread_count_comes_from_the_config_not_the_machine(data_dir, tmp_path):
    """The thread count orders the float sums (1 and 2 threads differ in the last bits here,
    docs/decisions.md "Reproducible training (issue 15)"): the config fixes it, the run records it."""
    process_threads = torch.get_num_threads()
    metrics = train(data_dir=data_dir, variant="tactile_left", out_dir=tmp_path,
                    config=load_config("tiny-trained", ["train.epochs=1", "train.threads=2"]),
                    train_trials=valid_trials(Dataset(data_dir))[:8], progress=False)
    assert metrics["machine"]["threads"] == 2 and torch.get_num_threads() == process_threads
    assert load_config("cpu").train.threads == 1
    assert threads_per_job(load_config("cpu").train, jobs=2, cpus=64) == 1  # not the machine's cores / jobs
    assert threads_per_job(load_config("gpu").train, jobs=2, cpus=64) == 32  # threads 0: cores / jobs


def test_runs_side_by_side_train_the_weights_of_runs_one_after_another(data_dir, tmp_path):
    """run_jobs (training/launch.py), as the study retrains its Table 2 networks: two runs in spawned
    processes at once give bit for bit the weights the same runs give one after another."""
    from safetensors.torch import load_file

    from training.launch import run_jobs

    trials = valid_trials(Dataset(data_dir))
    weights = {}
    for jobs_at_once in (1, 2):
        config = load_config("tiny-trained", ["train.epochs=1", "train.threads=1", f"evaluate.jobs={jobs_at_once}"])
        jobs = [dict(data_dir=str(data_dir), variant=variant, out_dir=str(tmp_path / f"{jobs_at_once}" / variant),
                     config=config, train_trials=trials, test_trials=None, extra={"split": "all-objects"})
                for variant in ("tactile_left", "vision")]
        run_jobs(jobs, config, cache_dir=None, progress=False)
        weights[jobs_at_once] = {variant: load_file(tmp_path / f"{jobs_at_once}" / variant / CHECKPOINT)
                                 for variant in ("tactile_left", "vision")}
    for variant in ("tactile_left", "vision"):
        one, two = weights[1][variant], weights[2][variant]
        assert one.keys() == two.keys() and all(torch.equal(one[k], two[k]) for k in one), variant


def test_train_command(data_dir, tmp_path):
    out = tmp_path / "run"
    assert _cli(["train", "--data", str(data_dir), "--model", "tactile_right", "--out", str(out),
                 "--config", "tiny-trained", "--set", "train.epochs=1", "--quiet"]) == 0
    metrics = json.loads((out / METRICS).read_text())
    assert metrics["test_accuracy"] is not None and metrics["split"]["split"] == 0
    assert _cli(["train", "--data", str(data_dir), "--model", "depth", "--out", str(tmp_path / "all"),
                 "--config", "tiny-trained", "--set", "train.epochs=1", "--all-objects", "--quiet"]) == 0
    every = json.loads((tmp_path / "all" / METRICS).read_text())
    assert every["train_trials"] + every["calibration"]["trials"] == 36 and every["calibration"]["trials"] == 6
    with pytest.raises(FileNotFoundError):
        _cli(["train", "--data", str(tmp_path / "nothing"), "--model", "vision", "--out", str(out)])


def test_table1_command_writes_every_row_and_resumes(data_dir, tmp_path):
    argv = ["table1", "--data", str(data_dir), "--out", str(tmp_path), "--config", "tiny", "--quiet",
            "--models", "tactile_left", "--set", "train.epochs=1", "--set", "evaluate.splits=2"]
    assert _cli(argv) == 0
    table = json.loads((tmp_path / "table1.json").read_text())
    assert [row["key"] for row in table["rows"]] == ["tactile_left", "indentation_svm", "depth_geometry", "chance"]
    assert all(len(row["accuracy_per_split"]) == 2 for row in table["rows"])
    # Every object of the collection is tested exactly once over the k folds (issue 28).
    pooled = table["predictions"]["trials"]
    assert len(pooled) == len(set(pooled)) == 36
    assert all(len(p) == 36 for p in table["predictions"]["predicted"].values())
    assert {(pair["a"], pair["b"]) for pair in table["comparisons"]} >= {("tactile_left", "chance"),
                                                                         ("camera_truth", "chance")}
    # Vision's ceiling stands apart from the rows, flagged as a reference (training/ceiling.py).
    assert [row["key"] for row in table["reference_rows"]] == ["camera_truth", "camera_truth_force"]
    assert all(row["reference"] and len(row["accuracy_per_split"]) == 2 for row in table["reference_rows"])
    assert "| Camera-visible ground truth (ceiling) |" in (tmp_path / "table1.md").read_text()
    assert (tmp_path / "table1.png").stat().st_size > 0
    assert "| Chance |" in (tmp_path / "table1.md").read_text()
    checkpoint = tmp_path / "split-1" / "tactile_left" / CHECKPOINT
    before = checkpoint.stat().st_mtime_ns
    assert _cli(argv) == 0  # finished runs are reused
    assert checkpoint.stat().st_mtime_ns == before


def test_mean_and_standard_error():
    mean, stderr = mean_and_stderr([0.7, 0.8, 0.9])
    assert mean == pytest.approx(0.8) and stderr == pytest.approx(0.1 / np.sqrt(3))


def test_building_the_command_line_does_not_import_torch():
    code = "import sys; from drake_grasp.cli import build_parser; build_parser(); sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_distributed_data_parallel_on_two_cpu_processes(data_dir, tmp_path):
    """torchrun with the gloo backend: both ranks train on their halves, rank 0 writes."""
    script = tmp_path / "ddp.py"
    script.write_text(
        "import sys\n"
        "from training.config import load_config\n"
        "from training.train import train\n"
        "config = load_config('tiny-trained', ['train.epochs=1', 'train.batch_size=4', 'data.resize_cache=false'])\n"
        "train(data_dir=sys.argv[1], variant='tactile_left', out_dir=sys.argv[2], config=config, progress=False)\n")
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
                           str(script), str(data_dir), str(out)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / METRICS).read_text())
    # 36 trials less the 6 of the object held out for the temperature: 15 per rank, 2 x 3 steps x 4.
    assert metrics["world_size"] == 2 and metrics["epochs"][0]["samples"] == 24
    assert (out / CHECKPOINT).is_file()
