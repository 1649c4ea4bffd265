"""Extending the rig in one or two places: a wrist camera added through the scenario and the
modality registry alone is rendered by the station, recorded by data collection, read back by
the dataset and learned from by a network that lists it; a network added as one entry of the
variant registry (drake_grasp/variants.py) is a command-line choice, a Table 1 row with its
comparisons, a line of the study's report and summary, and a Table 2 label."""

import argparse
import dataclasses as dc
import json

import numpy as np
import pytest

# Loaded before any simulation renders (training/scorer.py says why).
import torchvision  # noqa: F401
from pydrake.common.yaml import yaml_dump_typed

from drake_grasp import modalities
from drake_grasp.collection.runner import CollectionPlan, collect
from drake_grasp.commands.train import register_table1
from drake_grasp.dataset import Dataset
from drake_grasp.modalities import Modality
from drake_grasp.objects import catalog
from drake_grasp.scenario import load_scenario
from drake_grasp.selection.table2 import label
from drake_grasp.station import build_station
from studies.reproduction import report, summary
from training.config import load_config
from training.synthetic import write_synthetic_dataset
from training.train import CHECKPOINT, load_checkpoint, train
from training.variants import CAMERA, NETWORKS, VARIANTS, Variant

# A small camera on the gripper's palm, 5 cm beside it and looking along the fingers at the
# grasp centre (27.6 deg = atan(0.05 / 0.0955); models/wsg50_gelsight.sdf: grasp_center at z 0.1455).
WRIST_CAMERA = """
cameras:
  wrist:
    width: 32
    height: 24
    focal: !FovDegrees {x: 80.0, y: 60.0}
    renderer_name: kinect
    rgb: true
    depth: false
    X_PB:
      base_frame: wsg::body
      translation: [0.0, 0.05, 0.05]
      rotation: !Rpy {deg: [27.6, 0.0, 0.0]}
"""
WRIST = Modality("wrist_rgb", "color", sensor="wrist", station_port="wrist.rgb_image")


@pytest.fixture
def wrist_rig(monkeypatch, fast_scenario_yaml):
    """The registry entry and the network variant, added for this test only."""
    monkeypatch.setitem(modalities.MODALITIES, WRIST.name, WRIST)
    monkeypatch.setitem(NETWORKS, "wrist_vision", Variant(("wrist_rgb",), "Wrist vision", CAMERA))
    scenario = load_scenario(data=fast_scenario_yaml + WRIST_CAMERA)
    rigid = next(info.id for info in catalog() if info.split == "train" and not info.compliant and info.fits_gripper)
    scenario.object = dc.replace(scenario.object, catalog_id=rigid, file="")
    return scenario


def test_a_wrist_camera_from_the_scenario_is_collected_and_learned(wrist_rig, tmp_path):
    station = build_station(wrist_rig)
    image = station.diagram.GetOutputPort("wrist.rgb_image").Eval(station.diagram.CreateDefaultContext())
    assert (image.height(), image.width()) == (24, 32)

    plan = CollectionPlan(object_ids=(wrist_rig.object.catalog_id,), trials=2, shard_size=2,
                          scenario_yaml=yaml_dump_typed(wrist_rig))
    collect(tmp_path / "data", plan, workers=1, progress=False)
    dataset = Dataset(tmp_path / "data")
    assert "wrist_rgb" in dataset.modalities() and "rgb" in dataset.modalities()
    frames = dataset.read(0, ["wrist_rgb/ta", "wrist_rgb/tb", "wrist_rgb/tc", "label"])
    assert frames["wrist_rgb/tb"].shape == (24, 32, 3)
    # The camera rides on the gripper: at Tb (closed on the object) it sees another view than at
    # Ta (the arm at rest, away from the table).
    assert np.abs(frames["wrist_rgb/tb"].astype(int) - frames["wrist_rgb/ta"].astype(int)).mean() > 1.0

    # One object: none can be held out for a calibration temperature.
    config = load_config("tiny", ["train.steps=4", "train.select_every=2", "train.batch_size=2",
                                  "data.num_workers=0", "data.resize_cache=false", "train.calibration=none"])
    metrics = train(data_dir=tmp_path / "data", variant="wrist_vision", out_dir=tmp_path / "run", config=config,
                    progress=False)
    # The new camera's frozen ImageNet trunk was cached and its head trained for the step budget;
    # with nothing held out there is no model selection: the last step's weights are kept.
    assert metrics["steps"] == 4 and metrics["kept_step"] == 4
    model, _, checkpoint = load_checkpoint(tmp_path / "run" / CHECKPOINT, "cpu")
    assert checkpoint["variant"] == "wrist_vision" and list(model.trunks) == ["wrist_rgb"]


# A network the paper did not train: the front colour and depth images together.
VISION_DEPTH = Variant(("rgb", "depth"), "Vision + depth", CAMERA)


def test_a_network_added_to_the_registry_is_a_table1_row_and_a_table2_label(monkeypatch, tmp_path):
    monkeypatch.setitem(NETWORKS, "vision_depth", VISION_DEPTH)  # the one place
    assert VARIANTS["vision_depth"] == ("rgb", "depth")
    data = write_synthetic_dataset(tmp_path / "data", trials=36, objects=6, seed=3, rgb_shape=(45, 80),
                                   depth_shape=(27, 32), gelsight_shape=(60, 80), trials_per_shard=12,
                                   invalid_fraction=0.0)
    parser = argparse.ArgumentParser(prog="drake-grasp")
    register_table1(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["table1", "--data", str(data), "--out", str(tmp_path / "t1"), "--config", "tiny",
                              "--quiet", "--models", "vision,vision_depth", "--set", "train.epochs=1",
                              "--set", "evaluate.splits=2",
                              "--set", "evaluate.jobs=1"])  # in this process, which alone has the entry
    assert args.func(args) == 0
    table = json.loads((tmp_path / "t1" / "table1.json").read_text())
    # After the registry's other networks, before the rows that are not networks.
    assert [(row["key"], row["method"]) for row in table["rows"]][:3] == [
        ("vision", "Vision only"), ("vision_depth", "Vision + depth"), ("indentation_svm", "Indentation features")]
    assert "calibration" in table["rows"][1]
    # Its group's comparisons: a camera row, against chance and against vision's ceiling.
    pairs = {(c["a"], c["b"]) for c in table["comparisons"]}
    assert {("vision_depth", "chance"), ("vision_depth", "camera_truth")} <= pairs
    markdown = (tmp_path / "t1" / "table1.md").read_text()
    assert "| Vision + depth |" in markdown and "| Vision + depth | Chance |" in markdown
    section = "\n".join(report.table1_section(table))
    assert "| Vision + depth | - |" in section  # the paper has no number for it
    sentences = "\n".join(summary.modality_sentences(table))
    assert "Vision + depth" in sentences.split("against the camera-visible ceiling")[1]
    assert any(key == "vision_depth" for rows in summary.against_chance(table).values() for key, _, _ in rows)
    assert label("vision_depth+cem") == "Vision + depth (CEM search)"
