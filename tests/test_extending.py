"""Extending the rig in one or two places: a wrist camera added through the scenario and the
modality registry alone is rendered by the station, recorded by data collection, read back by
the dataset and learned from by a network that lists it."""

import dataclasses as dc

import numpy as np
import pytest

# Loaded before any simulation renders (training/scorer.py says why).
import torchvision  # noqa: F401
from pydrake.common.yaml import yaml_dump_typed

from drake_grasp import modalities
from drake_grasp.collection.runner import CollectionPlan, collect
from drake_grasp.dataset import Dataset
from drake_grasp.modalities import Modality
from drake_grasp.objects import catalog
from drake_grasp.scenario import load_scenario
from drake_grasp.station import build_station
from training.config import load_config
from training.train import CHECKPOINT, load_checkpoint, train
from training.variants import VARIANTS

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
    monkeypatch.setitem(VARIANTS, "wrist_vision", ("wrist_rgb",))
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
