"""Data collection: determinism across workers, resume after SIGKILL, corrupted shards, labels."""

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from drake_grasp.collection.runner import CollectionPlan, collect
from drake_grasp.collection.wear import gel_generations
from drake_grasp.dataset import Dataset, DatasetError, dataset_info
from drake_grasp.dataset.schema import image_keys, read_manifest, write_manifest
from drake_grasp.objects import catalog


def _two_rigid_objects():
    rigid = [info.id for info in catalog() if info.split == "train" and not info.compliant and info.fits_gripper]
    return tuple(rigid[:2])


@pytest.fixture(scope="module")
def make_plan(fast_scenario_yaml):
    """Plans on two rigid objects in the fast test scenario (conftest.py): about a second a trial."""
    def make(trials=4, seed=11):
        return CollectionPlan(object_ids=_two_rigid_objects(), trials=trials, seed=seed, shard_size=2,
                              scenario_yaml=fast_scenario_yaml)
    return make


def _all_arrays(directory):
    dataset = Dataset(directory)
    keys = ["trial_index", "label", "theta", "gripper_pose_tb", "outcome/lift_height_m"] + image_keys()
    return {key: np.stack([dataset.read(i, [key])[key] for i in range(len(dataset))]) for key in keys}


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory, make_plan):
    out = tmp_path_factory.mktemp("one_worker")
    collect(out, make_plan(), workers=1, progress=False)
    return out


def test_two_workers_equal_one_worker_trial_by_trial(one_worker, make_plan, tmp_path):
    collect(tmp_path, make_plan(), workers=2, progress=False)
    a, b = _all_arrays(one_worker), _all_arrays(tmp_path)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_dataset_has_every_trial_once_with_its_images(one_worker):
    dataset = Dataset(one_worker, verify=True)
    assert list(dataset.column("trial_index")) == [0, 1, 2, 3]
    images = dataset.read(1, ["rgb/ta", "gelsight_left/tb", "pressure_right/tb", "depth/tc"])
    assert images["rgb/ta"].shape == (36, 64, 3)
    assert images["gelsight_left/tb"].shape == (48, 64, 3)
    assert images["depth/tc"].shape == (53, 64)


def test_labels_agree_with_the_objects_final_height(one_worker):
    dataset = Dataset(one_worker)
    valid = dataset.column("valid")
    label = dataset.column("label")[valid]
    lift = dataset.column("outcome/lift_height_m")[valid]
    assert len(label) > 0
    assert np.all(lift[label == 1] >= 0.08)
    # A failure either never rose, or rose without both gels on it at Tc.
    assert np.all((lift[label == 0] < 0.08) | (label[label == 0] == 0))


def test_every_lifted_trial_records_its_slip_and_only_failures_fall(one_worker):
    """The lift's slip series (drake_grasp/slip.py): a held object moves with the gels (below the
    slip speed) and never lags past the success margin; a failed lift falls, after it slipped."""
    from drake_grasp import slip

    dataset = Dataset(one_worker)
    valid, label = dataset.column("valid"), dataset.column("label")
    speed, lag = dataset.column("lift/slip_speed"), dataset.column("lift/object_lag")
    onset, fall = dataset.column("outcome/slip_onset_s"), dataset.column("outcome/fall_s")
    assert speed.shape == lag.shape == (4, slip.SERIES_SAMPLES)
    for i in np.flatnonzero(valid):
        assert not np.isnan(speed[i, 0]) and np.isnan(speed[i, -1])  # from the lift's start to Tc
        if label[i] == 1:
            assert np.isnan(fall[i]) and np.isnan(onset[i]) and np.nanmax(speed[i]) < slip.SLIP_SPEED_M_PER_S
        elif np.nanmax(lag[i]) > 0.01:  # a lift that left the object behind
            assert fall[i] >= onset[i] >= 0.0
    assert (label[valid] == 1).any()
    from studies import slip_before_fall

    summary = slip_before_fall.summarise_dataset(dataset)
    assert summary["held"] == int((label[valid] == 1).sum()) and summary["false_alarms"]["count"] == 0


def test_dataset_info_reports_counts(one_worker):
    info = dataset_info(one_worker)
    assert info["trials"] == 4 and info["valid"] <= 4
    assert set(info["per_object"]) == set(_two_rigid_objects())
    for key in ("success_rate", "invalid_reasons", "gel_replacements"):
        assert key in info


def test_corrupted_shard_is_reported_by_name_and_recollected(one_worker, make_plan, tmp_path):
    for path in one_worker.iterdir():
        (tmp_path / path.name).write_bytes(path.read_bytes())
    shard = tmp_path / "shard-000001.h5"
    shard.write_bytes(shard.read_bytes()[: shard.stat().st_size // 2])  # truncated
    with pytest.raises(DatasetError, match="shard-000001.h5"):
        dataset_info(tmp_path)
    collect(tmp_path, make_plan(), workers=1, progress=False)
    np.testing.assert_array_equal(_all_arrays(tmp_path)["rgb/tb"], _all_arrays(one_worker)["rgb/tb"])


def test_killed_collection_resumes_without_loss_or_duplicates(one_worker, make_plan, fast_scenario_file, tmp_path):
    plan = make_plan()
    objects = ",".join(plan.object_ids)
    out = tmp_path / "data"
    command = [sys.executable, "-m", "drake_grasp.cli", "collect", "--objects", objects, "--trials", "4",
               "--workers", "1", "--out", str(out), "--seed", "11", "--shard-size", "2",
               "--scenario", str(fast_scenario_file), "--no-progress"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and process.poll() is None:
        manifest = out / "manifest.json"
        if manifest.is_file() and len(json.loads(manifest.read_text()).get("shards", {})) >= 1:
            break
        time.sleep(0.2)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert len(read_manifest(out)["shards"]) < 2, "the kill came too late to test a resume"
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    resumed = _all_arrays(out)
    assert list(resumed["trial_index"]) == [0, 1, 2, 3]
    reference = _all_arrays(one_worker)
    for key in ("label", "theta", "rgb/tb", "gelsight_right/tb"):
        np.testing.assert_array_equal(resumed[key], reference[key], err_msg=key)


def test_a_different_collection_in_the_same_directory_is_refused(one_worker, make_plan, tmp_path):
    for path in one_worker.iterdir():
        (tmp_path / path.name).write_bytes(path.read_bytes())
    other = make_plan(seed=12)
    with pytest.raises(ValueError, match="seed"):
        collect(tmp_path, other, workers=1, progress=False)


def test_a_collection_made_over_other_defaults_is_not_resumed(one_worker, make_plan, tmp_path):
    # The same scenario text read over other defaults (a default changed since, say how a hold
    # ends) is other physics: resuming would mix two simulations in one dataset.
    for path in one_worker.iterdir():
        (tmp_path / path.name).write_bytes(path.read_bytes())
    manifest = read_manifest(tmp_path)
    manifest["scenario_resolved_hash"] = "0" * 16
    write_manifest(tmp_path, manifest)
    with pytest.raises(ValueError, match="other scenario defaults"):
        collect(tmp_path, make_plan(trials=6), workers=1, progress=False)
    assert read_manifest(tmp_path) == manifest  # refused before anything is written


def test_ray_backend_runs_a_small_collection(one_worker, make_plan, tmp_path):
    ray = pytest.importorskip("ray")
    try:
        collect(tmp_path, make_plan(trials=2), workers=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    np.testing.assert_array_equal(_all_arrays(tmp_path)["theta"], _all_arrays(one_worker)["theta"][:2])


def test_right_gel_is_replaced_more_often_than_the_left():
    left, right = gel_generations(0, 9269)
    assert right > left >= 1
    assert gel_generations(0, 9269) == gel_generations(0, 9269)
    assert gel_generations(0, 0) == (0, 0)


def test_shards_store_their_provenance(one_worker):
    with h5py.File(one_worker / "shard-000000.h5", "r") as f:
        for key in ("software_version", "scenario_hash", "dataset_seed", "schema_version"):
            assert key in f.attrs


def test_render_trial_writes_every_snapshot_and_the_chronology(one_worker, tmp_path, capsys):
    from drake_grasp import cli

    assert cli.main(["render", "--trial", f"{one_worker}:1", "--out", str(tmp_path), "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    assert any(f.endswith("chronology.png") for f in files)
    assert sum("gelsight" in f for f in files) == 6 and sum("rgb" in f for f in files) == 3
    assert all(os.path.getsize(f) > 0 for f in files)
    assert cli.main(["render", "--trial", f"{one_worker}:9", "--out", str(tmp_path)]) == 2
