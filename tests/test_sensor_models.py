"""Datasets record the sensor models that made them (schema 2); training and evaluation refuse to
mix versions unless told to; version 1 datasets still read, saying what they are."""

import json
import re

import h5py
import pytest

from drake_grasp import sensor_models
from drake_grasp.dataset import Dataset, dataset_info
from drake_grasp.dataset.reader import require_same_sensors
from drake_grasp.dataset.schema import SCHEMA_VERSION, SENSOR_MODELS_ATTR, file_sha256, read_manifest, write_manifest
from drake_grasp.sensor_models import SensorModelMismatch

# torch (through training.train) is imported here, at collection, before any test renders a
# camera: torch loaded after a VTK render in the same process crashed it (training/scorer.py).
from training.config import load_config
from training.scorer import require_simulator_sensors
from training.synthetic import write_synthetic_dataset
from training.train import train

DEPTH = sensor_models.current()["depth_camera"]
EXACT_DEPTH = {**sensor_models.current(), "depth_camera": "1"}


def small(tmp_path, name, **kwargs):
    return write_synthetic_dataset(tmp_path / name, trials=8, objects=2, trials_per_shard=4, **kwargs)


def test_shards_and_manifest_record_the_current_models(tmp_path):
    store = Dataset(small(tmp_path, "now"))
    assert store.schema_version == SCHEMA_VERSION == 2
    assert store.sensor_models() == sensor_models.current()
    assert store.check_sensor_models() == []
    info = dataset_info(store.directory)
    assert info["sensor_models"]["depth_camera"] == sensor_models.SENSOR_MODELS["depth_camera"]
    assert "depth_camera" in info["sensors"]


def test_a_version_1_dataset_still_reads_and_says_what_it_is(tmp_path):
    store = Dataset(small(tmp_path, "old", sensors=None))
    assert store.schema_version == 1 and store.sensor_models() is None
    assert len(store) == 8 and store.check_sensor_models() == []
    assert "schema_version 1" in store.sensor_note()
    assert "without the Kinect noise" in store.sensor_note()
    assert dataset_info(store.directory)["schema_version"] == 1


def test_a_dataset_mixing_shard_versions_is_refused_unless_allowed(tmp_path):
    directory = small(tmp_path, "mixed")
    shard = directory / "shard-000001.h5"
    with h5py.File(shard, "a") as f:
        f.attrs[SENSOR_MODELS_ATTR] = json.dumps(EXACT_DEPTH)
    manifest = read_manifest(directory)
    manifest["shards"]["shard-000001.h5"]["sha256"] = file_sha256(shard)
    write_manifest(directory, manifest)
    store = Dataset(directory)
    with pytest.raises(SensorModelMismatch, match=rf"shard-000001\.h5.*depth_camera {re.escape(DEPTH)} != 1"):
        store.check_sensor_models()
    assert store.check_sensor_models(allow_mixed=True) == [f"depth_camera {DEPTH} != 1"]
    assert dataset_info(directory)["sensor_model_mismatches"] == [f"depth_camera {DEPTH} != 1"]


def test_training_refuses_train_and_test_data_of_different_versions(tmp_path):
    new, old = small(tmp_path, "new"), small(tmp_path, "exact", sensors=EXACT_DEPTH)
    with pytest.raises(SensorModelMismatch) as refused:
        train(data_dir=new, test_data_dir=old, variant="tactile", out_dir=tmp_path / "run",
              config=load_config("cpu", []), progress=False)
    message = str(refused.value)
    assert str(new) in message and str(old) in message and "--allow-mixed-sensors" in message
    assert DEPTH in message and "depth_camera 1" in message
    assert require_same_sensors(Dataset(new), Dataset(old), allow_mixed=True) == [f"depth_camera {DEPTH} != 1"]
    # A version 1 dataset is another version too; a real one is never compared.
    with pytest.raises(SensorModelMismatch, match="unrecorded"):
        require_same_sensors(Dataset(new), Dataset(small(tmp_path, "v1", sensors=None)))


def test_a_checkpoint_of_other_sensor_models_is_refused_in_the_simulator_unless_allowed():
    assert require_simulator_sensors({"sensor_models": sensor_models.current()}, "run/checkpoint") == []
    with pytest.raises(SensorModelMismatch, match=r"run/checkpoint \(its training data\).*this simulator"):
        require_simulator_sensors({"sensor_models": EXACT_DEPTH}, "run/checkpoint")
    with pytest.raises(SensorModelMismatch, match="unrecorded"):
        require_simulator_sensors({}, "run/checkpoint")  # older than the record
    assert require_simulator_sensors({}, "run/checkpoint", allow_mixed=True)


def test_the_commands_take_the_override():
    from drake_grasp.cli import build_parser

    parser = build_parser()
    for argv in (["train", "--data", "d", "--out", "o", "--model", "tactile"], ["table1", "--data", "d", "--out", "o"],
                 ["evaluate", "--model", "baseline", "--out", "o"]):
        assert parser.parse_args([*argv, "--allow-mixed-sensors"]).allow_mixed_sensors
        assert not parser.parse_args(argv).allow_mixed_sensors


def test_the_loop_checks_a_network_against_the_sensors_of_the_scenario_it_sees(tmp_path):
    # A study run with a calibrated GelSight trains on that sensor's images and evaluates in its
    # scenario: the check is against that scenario's sensors, not the default one's.
    from drake_grasp.collection.portable import portable
    from drake_grasp.scenario import gelsight_sensors, load_scenario
    from drake_grasp.selection import runner

    scenario_yaml = ("gelsights:\n  gelsight_left: {sensor: taxim-ball-4mm}\n"
                     "  gelsight_right: {sensor: taxim-ball-4mm}\n")
    scenario = load_scenario(data=scenario_yaml)
    calibrated = sensor_models.current(gelsight_sensors(scenario))
    assert calibrated != sensor_models.current()
    meta = {"sensor_models": calibrated}
    assert require_simulator_sensors(meta, "run/checkpoint", simulator_sensors=calibrated) == []
    with pytest.raises(SensorModelMismatch, match="gelsight_optics"):
        require_simulator_sensors(meta, "run/checkpoint")  # the default scenario's simulator

    seen = []

    class Loader:
        def checkpoint(self, model):
            return tmp_path / model

        def variant(self, checkpoint):
            return "tactile"

        def load(self, checkpoint, device, threads, sensors=None, calibrated=True):
            seen.append(sensors)
            return object()

    (tmp_path / "run-calibrated").write_bytes(b"")
    # What the tasks carry of the scenario (runner.tasks_for) records its sensors, as the worker checks them.
    runner._scorer(runner.Scheme(str(tmp_path / "run-calibrated"), loader=Loader()),
                   portable(scenario_yaml).sensor_models)
    assert seen == [calibrated]
