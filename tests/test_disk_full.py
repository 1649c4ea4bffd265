"""A full disk or an I/O error (issue 19, drake_grasp/storage.py): an error naming the path and the
space needed, nothing half-written kept or listed, and the same command resumes once there is room.

The full disk is simulated: `os.fsync` fails with ENOSPC for one file (ext4 reports a full disk
there with delayed allocation), or the free space the collector checks before a shard is 0."""

import errno
import json
import os

import numpy as np
import pytest

from drake_grasp import storage
from drake_grasp.cli import main
from drake_grasp.dataset import Dataset
from drake_grasp.dataset.schema import read_manifest
from drake_grasp.objects import catalog
from drake_grasp.storage import StorageError
from studies.reproduction.digest import collection_digest
from studies.reproduction.stages import Stage
from training.cache import build_cache
from training.config import load_config
from training.synthetic import write_synthetic_dataset
from training.train import CHECKPOINT, METRICS, train


def fail_fsync_of(monkeypatch, fragment: str):
    """Every fsync of a file whose path contains `fragment` fails as a full disk does."""
    real = os.fsync

    def fsync(fd):
        if fragment in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)


def _leftovers(folder) -> list:
    return sorted(p.name for p in folder.rglob(storage.PARTIAL_PATTERN)) + sorted(
        p.name for p in folder.rglob(".drake-grasp.lock"))


def test_a_failed_write_keeps_the_old_file_and_names_path_and_size(tmp_path, monkeypatch):
    path = tmp_path / "metrics.json"
    storage.write_json(path, {"epoch": 1})
    fail_fsync_of(monkeypatch, "metrics.json")
    with pytest.raises(StorageError, match=rf"{path}: the disk is full .*needs about 1.0 kB, .* free; free some"):
        storage.write_bytes(path, b"x" * 1000)
    assert json.loads(path.read_text()) == {"epoch": 1} and _leftovers(tmp_path) == []
    with pytest.raises(StorageError, match=r"needs about 2.0 MB, 0 B free"):
        monkeypatch.setattr(storage, "free_bytes", lambda _: 0)
        storage.require_space(tmp_path, 2_000_000, "a shard")


def _rigid_object():
    return next(i.id for i in catalog() if i.split == "train" and not i.compliant and i.fits_gripper)


def test_collection_on_a_full_disk_is_an_error_and_resumes(tmp_path, monkeypatch, capsys, fast_scenario_file):
    out, reference = tmp_path / "data", tmp_path / "reference"
    args = ["collect", "--objects", _rigid_object(), "--trials", "2", "--shard-size", "1", "--workers", "1",
            "--seed", "4", "--scenario", str(fast_scenario_file), "--no-progress"]
    checks = []
    real_free = storage.free_bytes

    def free_bytes(path):  # the disk fills after the first shard: the second does not fit
        checks.append(path)
        return real_free(path) if len(checks) == 1 else 0

    monkeypatch.setattr(storage, "free_bytes", free_bytes)
    assert main(args + ["--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "shard-000001.h5" in error and "needs about" in error, error
    assert list(read_manifest(out)["shards"]) == ["0"] and _leftovers(out) == []
    monkeypatch.setattr(storage, "free_bytes", real_free)

    manifest_before = (out / "manifest.json").read_text()
    fail_fsync_of(monkeypatch, "manifest.json")  # the manifest itself cannot be rewritten
    assert main(args + ["--out", str(out)]) == 2
    assert "manifest.json: the disk is full" in capsys.readouterr().err
    assert (out / "manifest.json").read_text() == manifest_before and _leftovers(out) == []
    monkeypatch.undo()

    assert main(args + ["--out", str(out)]) == 0  # space freed: the same command finishes the dataset
    assert main(args + ["--out", str(reference)]) == 0
    assert list(Dataset(out, verify=True).column("trial_index")) == [0, 1]
    assert collection_digest(out) == collection_digest(reference)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=16, objects=4, seed=3,
                                   rgb_shape=(36, 64), depth_shape=(27, 32), gelsight_shape=(48, 64),
                                   trials_per_shard=8, invalid_fraction=0.0)


def test_training_on_a_full_disk_leaves_no_finished_looking_run(data_dir, tmp_path, monkeypatch):
    config = load_config("tiny-trained", ["train.epochs=1", "data.resize_cache=false"])
    run = dict(data_dir=data_dir, variant="tactile", out_dir=tmp_path, config=config, train_trials=np.arange(10),
               test_trials=np.arange(10, 16), progress=False)
    fail_fsync_of(monkeypatch, CHECKPOINT)
    with pytest.raises(StorageError, match=rf"{tmp_path / CHECKPOINT}: the disk is full.*needs about .*MB"):
        train(**run)
    metrics = json.loads((tmp_path / METRICS).read_text())  # the per-epoch record, never a finished run's
    assert "test_accuracy" not in metrics and not (tmp_path / CHECKPOINT).exists() and _leftovers(tmp_path) == []
    monkeypatch.undo()
    assert "test_accuracy" in train(**run) and (tmp_path / CHECKPOINT).is_file()


def test_a_resize_cache_that_cannot_fit_is_refused_before_any_array(data_dir, tmp_path, monkeypatch):
    config = load_config("tiny")
    monkeypatch.setattr(storage, "free_bytes", lambda _: 10_000)
    with pytest.raises(StorageError, match=r"resize_cache: not enough disk space for the resize cache \(16 trials\)"):
        build_cache(data_dir, np.arange(16), config.data, tmp_path / "resize_cache", progress=False)
    assert list((tmp_path / "resize_cache").iterdir()) == []


def test_an_evaluation_on_a_full_disk_writes_no_summary(tmp_path, monkeypatch):
    from drake_grasp.selection import runner

    outcome = {"object_id": "heldout-a", "trial": 0, "success": True, "attempts": 1, "status": "lifted",
               "score_s": 0.0, "wall_s": 1.0}
    monkeypatch.setattr(runner, "run_tasks", lambda *args, **kwargs: iter([[outcome]]))  # no simulation
    plan = runner.EvaluationPlan(object_ids=("heldout-a",), trials_per_object=1)
    fail_fsync_of(monkeypatch, runner.SUMMARY)
    with pytest.raises(StorageError, match=f"{runner.SUMMARY}: the disk is full"):
        runner.evaluate(plan, runner.Scheme(), tmp_path, progress=False)
    assert not (tmp_path / runner.SUMMARY).exists() and _leftovers(tmp_path) == []
    monkeypatch.undo()
    monkeypatch.setattr(runner, "run_tasks", lambda *args, **kwargs: iter([[outcome]]))
    assert runner.evaluate(plan, runner.Scheme(), tmp_path, progress=False)["successes"] == 1
    assert runner.read_outcomes(tmp_path) == [outcome]


def test_a_stage_whose_record_cannot_be_written_is_not_finished(tmp_path, monkeypatch):
    stage = Stage(tmp_path, "table2", {"x": 1})
    writes = []
    real = storage.write_text

    def write_text(path, text):
        writes.append(path)
        if len(writes) == 3:  # the record that would say finished
            raise storage.write_error(path, OSError(errno.ENOSPC, "No space left on device"), len(text))
        real(path, text)

    monkeypatch.setattr(storage, "write_text", write_text)
    with pytest.raises(StorageError, match="stage.json: the disk is full"):
        stage.run(lambda folder: {"done": 1}, log=lambda _: None)
    monkeypatch.undo()
    assert stage.status() == "resume"
    assert stage.run(lambda folder: {"done": 2}, log=lambda _: None)["result"] == {"done": 2}
    assert stage.status() == "done"


def test_partial_files_of_gone_writers_are_removed_and_a_live_ones_kept(tmp_path):
    live = os.getppid()  # alive for the whole test
    gone = tmp_path / f".shard-000001.h5.{2 ** 22 + 17}.partial.h5"  # above Linux's default pid_max: no such process
    kept = tmp_path / f".shard-000002.h5.{live}.partial.h5"
    for path in (gone, kept):
        path.write_bytes(b"half")
    assert storage.remove_partials(tmp_path) == [gone.name] and kept.exists()
