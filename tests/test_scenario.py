"""Scenario loading: defaults, layering, and errors that name what is wrong."""

import pytest

from drake_grasp.scenario import Scenario, load_scenario, resolved_scenario_hash
from drake_grasp.station import build_station


def test_defaults_set_the_contact_approximation_explicitly():
    scenario = load_scenario()
    assert scenario.plant_config.discrete_contact_approximation == "sap"
    assert scenario.plant_config.contact_model == "hydroelastic_with_fallback"


def test_yaml_overrides_are_layered_on_defaults(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text("object:\n  shape: cylinder\n  size: [0.03, 0.12]\nseed: 7\n")
    scenario = load_scenario(str(path), data="object: {mass_kg: 0.5}")
    assert (scenario.object.shape, scenario.object.size, scenario.object.mass_kg) == ("cylinder", [0.03, 0.12], 0.5)
    assert scenario.seed == 7
    assert scenario.plant_config.time_step == Scenario().plant_config.time_step


def test_unknown_key_is_named():
    with pytest.raises(ValueError, match="frobnicate"):
        load_scenario(data="object: {frobnicate: 3}")


def test_negative_force_is_named():
    with pytest.raises(ValueError, match=r"wsg.default_force_n = -3.0 N"):
        load_scenario(data="wsg: {default_force_n: -3}")


@pytest.mark.parametrize("data, match", [
    ("object: {mass_kg: 0}", "object.mass_kg"),
    ("object: {shape: torus}", "object.shape"),
    ("object: {shape: sphere, size: [0.02, 0.03]}", "object.size"),
    ("plant_config: {time_step: -0.001}", "time_step"),
])
def test_impossible_values_are_named(data, match):
    with pytest.raises(ValueError, match=match):
        load_scenario(data=data)


def test_missing_object_file_is_named(tmp_path):
    missing = tmp_path / "no_such_object.sdf"
    with pytest.raises(FileNotFoundError, match="no_such_object.sdf"):
        load_scenario(data=f"object: {{file: {missing}}}")


def test_missing_directives_file_is_named(tmp_path):
    scenario = Scenario(directives=str(tmp_path / "missing_scene.dmd.yaml"))
    with pytest.raises(FileNotFoundError, match="missing_scene.dmd.yaml"):
        build_station(scenario)


def test_missing_scenario_file_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.yaml"):
        load_scenario(str(tmp_path / "nope.yaml"))


def test_the_simulated_cameras_and_trainings_camera_geometry_are_the_same_rig():
    """Both read drake_grasp/rig.py: the crop box training computes is of the camera that rendered."""
    import numpy as np
    from pydrake.math import RigidTransform, RollPitchYaw

    from drake_grasp import rig
    from training.config import DataConfig

    scenario, data = Scenario(), DataConfig()
    for camera, geometry, size in ((scenario.cameras["kinect_color"], data.rgb_camera, rig.KINECT_COLOR_SIZE_PX),
                                   (scenario.cameras["kinect_depth"], data.depth_camera, rig.KINECT_DEPTH_SIZE_PX)):
        X_WC = camera.X_PB.GetDeterministicValue()
        expected = RigidTransform(RollPitchYaw(np.deg2rad(geometry.rpy_deg)), geometry.position_m)
        assert X_WC.IsExactlyEqualTo(expected)
        assert (camera.width, camera.height) == size
        # The field of view training assumes is the one the renderer used.
        width_fov = 2 * np.degrees(np.arctan(camera.width / (2 * camera.focal_x())))
        assert width_fov == pytest.approx(geometry.fov_deg[0], abs=1e-9)
    assert data.depth_camera.position_m[1] - data.rgb_camera.position_m[1] == pytest.approx(rig.KINECT_IR_OFFSET_M)


def test_the_resolved_hash_follows_the_physics_not_the_text():
    # Stating a default changes the text, not the physics; changing it changes the physics.
    default = resolved_scenario_hash("")
    assert resolved_scenario_hash("procedure: {end_still_hold: true}") == default
    assert resolved_scenario_hash("procedure: {end_still_hold: false}") != default
