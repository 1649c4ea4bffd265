"""A scenario as a collection task carries it (drake_grasp/collection/portable.py): a GelSight
sensor file's content in place of its path, so a worker needs no file, and the same gel optics and
sensor-model record as the scenario it stands for. tests/test_ray_cluster.py collects with it on
a cluster whose workers may not open the file."""

from pathlib import Path

import pytest
from pydrake.common.yaml import yaml_dump_typed

from drake_grasp.collection.portable import portable
from drake_grasp.scenario import Scenario, load_scenario
from drake_grasp.sensor_models import current, gelsight_sensor_version

SENSOR_FILES = Path(__file__).resolve().parents[1] / "drake_grasp" / "gelsight" / "sensors"


def test_a_sensor_file_travels_as_its_optics_and_its_record(fast_scenario_yaml, tmp_path):
    sensor = tmp_path / "my-gelsight.yaml"
    sensor.write_bytes((SENSOR_FILES / "taxim_ball_4mm.yaml").read_bytes())
    scenario = load_scenario(data=fast_scenario_yaml)
    scenario.gelsights["gelsight_left"].sensor = str(sensor)
    scenario.gelsights["gelsight_right"].enabled = False  # disabled, with the file too: validated all the same
    scenario.gelsights["gelsight_right"].sensor = str(sensor)
    text = yaml_dump_typed(scenario, schema=Scenario)

    sent = portable(text)
    assert sent.sensor_models == current([str(sensor)])  # the enabled gel's
    assert sent.sensor_models["gelsight_optics"] == gelsight_sensor_version(str(sensor))  # "file:<SHA-256 prefix>"
    assert sent.sensor_models["gelsight_optics"].startswith("file:")
    assert str(sensor) not in sent.scenario_yaml
    sensor.rename(tmp_path / "elsewhere.yaml")  # a worker's node: the file is not there
    with pytest.raises(ValueError, match="gelsights.gelsight_left.sensor: unknown GelSight sensor"):
        load_scenario(data=text)
    on_worker = load_scenario(data=sent.scenario_yaml)
    (tmp_path / "elsewhere.yaml").rename(sensor)
    for name, gel in load_scenario(data=text).gelsights.items():
        assert on_worker.gelsights[name].resolved_optics() == gel.resolved_optics(), name
        assert on_worker.gelsights[name].enabled == gel.enabled
    worker_optics = on_worker.gelsights["gelsight_left"].resolved_optics()
    assert worker_optics.height_px == 48  # the scenario's image size, the file's optics:
    assert worker_optics != load_scenario(data=fast_scenario_yaml).gelsights["gelsight_left"].resolved_optics()


def test_a_scenario_of_named_sensors_travels_as_its_own_text(fast_scenario_yaml):
    assert portable(fast_scenario_yaml).scenario_yaml == fast_scenario_yaml
    assert portable("").scenario_yaml == ""
    calibrated = load_scenario(data=fast_scenario_yaml)
    calibrated.gelsights["gelsight_left"].sensor = "taxim-ball-4mm"  # part of the install: its name is enough
    text = yaml_dump_typed(calibrated, schema=Scenario)
    assert portable(text).scenario_yaml == text
    assert portable(text).sensor_models["gelsight_optics"] == "1+2-calibrated-taxim-ball-4mm"
