"""`drake-grasp gelsight calibrate` on synthetic presses: rendered with known optics, fitted back;
and the refusals (wrong shapes, no background, a ball that cannot have made the imprints)."""

import dataclasses

import cv2
import numpy as np
import pytest

from drake_grasp import cli, sensor_models
from drake_grasp.gelsight import sensor_file
from drake_grasp.gelsight.calibration import calibrate
from drake_grasp.gelsight.calibration_model import BallPressModel, nominal_identity
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.presses import load_presses
from drake_grasp.gelsight.renderer import GelSightRenderer
from drake_grasp.gelsight.sensor_file import dump_sensor, load_sensor

SHAPE = (48, 64)  # rows, columns: a 20 x 15 mm face at 0.3125 mm/px
MM_PER_PX = 0.3125
BALL_M = 0.002
# Known optics, far from the hand-set ones the fit starts from: the LEDs in the mirror order
# (R, G, B counter-clockwise on screen, like the real sensor), each at its own elevation, a
# compressive camera response, wide spreading and strong shadows.
TRUE = dataclasses.replace(
    OpticsConfig(), led_azimuths_deg=[10.0, 250.0, 130.0], led_elevations_deg=[12.0, 16.0, 20.0],
    response_exponent=0.7, response_white_dn=330.0, surface_blur_m=4e-4, shadow_strength=0.5,
    shadow_softness_m=2e-4, vignetting=0.2, noise_sigma_dn=0.0)
# (x, y) pixels and depth (m) of each press; press 4 is held out (hold_out_every=5).
PRESSES = [(20.0, 18.0, 8e-4), (42.0, 20.0, 1.1e-3), (24.0, 31.0, 6e-4), (40.0, 30.0, 1.3e-3),
           (31.0, 24.0, 9e-4), (33.0, 16.0, 1.0e-3)]


def synthetic_presses(tmp_path, optics=TRUE, name="presses.npz"):
    """An .npz laid out as ObjectFolder's dataPack (B, G, R), rendered with `optics`."""
    model = BallPressModel(SHAPE, MM_PER_PX, BALL_M)
    renderer = model.renderer(optics)
    background = np.clip(np.rint(renderer.camera_dn(np.zeros(SHAPE, np.float32))), 0, 255).astype(np.uint8)
    images = [np.clip(np.rint(model.render(renderer, (x, y), d, background)), 0, 255).astype(np.uint8)
              for x, y, d in PRESSES]
    radii = [np.sqrt(2 * BALL_M * d - d**2) * 1e3 / MM_PER_PX for _, _, d in PRESSES]
    bgr = [cv2.cvtColor(im, cv2.COLOR_RGB2BGR) for im in images]
    path = tmp_path / name
    np.savez(path, imgs=np.stack(bgr), f0=cv2.cvtColor(background, cv2.COLOR_RGB2BGR),
             touch_center=np.array([(x + 0.7, y - 0.6) for x, y, _ in PRESSES]), touch_radius=np.rint(radii))
    return path


def test_presses_rendered_with_known_optics_are_fitted_back(tmp_path):
    presses = load_presses(synthetic_presses(tmp_path))
    result = calibrate(presses, ball_radius_m=BALL_M, mm_per_px=MM_PER_PX, hold_out_every=5, max_nfev=40,
                       fit_downsample=1, progress=lambda message: None)
    fitted = result.optics
    assert result.test_indices == [4]
    assert "counter-clockwise" in result.arrangement
    # Stated tolerances: the image is reproduced within the 8-bit rounding's order (fitted and
    # held-out presses alike), the geometry within a tenth of a pixel's order, and the optics
    # within a few degrees / a few per cent (some of them trade against each other a little).
    assert np.max(result.rmse_dn) < 2.0
    assert np.allclose(result.geometry[:, :2], [(x, y) for x, y, _ in PRESSES], atol=0.5)
    assert np.allclose(result.geometry[:, 2], [d for _, _, d in PRESSES], rtol=0.1)
    turned = (np.asarray(fitted.led_azimuths_deg) - TRUE.led_azimuths_deg + 180) % 360 - 180
    assert np.all(np.abs(turned) < 5.0)
    assert np.allclose(fitted.led_elevations_deg, TRUE.led_elevations_deg, atol=4.0)
    assert abs(fitted.response_exponent - TRUE.response_exponent) < 0.1
    assert abs(fitted.surface_blur_m - TRUE.surface_blur_m) < 1.5e-4
    assert abs(fitted.shadow_strength - TRUE.shadow_strength) < 0.25


def test_calibrated_render_is_the_camera_model_quantised_and_the_hand_set_path_is_untouched():
    optics = dataclasses.replace(TRUE.with_resolution(*SHAPE))
    renderer = GelSightRenderer(optics, nominal_identity(optics))
    model = BallPressModel(SHAPE, 24.0 / SHAPE[1], BALL_M)
    surface = model.surface((30.0, 20.0), 1e-3)
    expected = np.clip(np.rint(renderer.camera_dn(surface)), 0, 255)
    assert np.array_equal(renderer.render(surface), expected.astype(np.uint8))
    hand_set = OpticsConfig().with_resolution(*SHAPE)
    assert hand_set.hand_set_pipeline and not optics.hand_set_pipeline


def test_sensor_files_round_trip_with_units_and_refuse_unknown_fields(tmp_path):
    text = dump_sensor(TRUE, ["header"])
    assert "# below 1 the camera compresses brightening" in text and "(metres)" in text
    path = tmp_path / "sensor.yaml"
    path.write_text(text)
    assert load_sensor(path) == TRUE
    path.write_text(text + "led_brightness: 3\n")
    with pytest.raises(ValueError, match="unknown sensor fields"):
        load_sensor(path)
    path.write_text("response_exponent: fast\n")
    with pytest.raises(ValueError, match="response_exponent must be a number"):
        load_sensor(path)


def test_named_sensors_record_their_version_and_the_default_is_unchanged():
    assert sensor_models.current() == sensor_models.current(["hand-set", "hand-set"]) == sensor_models.SENSOR_MODELS
    assert sensor_file.sensor_optics("hand-set") == OpticsConfig()
    with pytest.raises(ValueError, match="unknown GelSight sensor 'brand-new'"):
        sensor_models.current(["brand-new"])


def _calibrate(capsys, *args):
    status = cli.main(["gelsight", "calibrate", "--ball-radius", "0.002", "--mm-per-px", str(MM_PER_PX),
                       "--out", "unused.yaml", *args])
    return status, capsys.readouterr().err


def test_the_command_refuses_images_of_the_wrong_shape(tmp_path, capsys):
    np.savez(tmp_path / "grey.npz", imgs=np.zeros((3, 48, 64), np.uint8), f0=np.zeros((48, 64, 3), np.uint8))
    status, err = _calibrate(capsys, "--presses", str(tmp_path / "grey.npz"))
    assert status == 2 and "presses must be colour images (N, H, W, 3), got shape (3, 48, 64)" in err
    np.savez(tmp_path / "mismatch.npz", imgs=np.zeros((3, 48, 64, 3), np.uint8), f0=np.zeros((40, 64, 3), np.uint8))
    status, err = _calibrate(capsys, "--presses", str(tmp_path / "mismatch.npz"))
    assert status == 2 and "presses are 48 x 64 px but the background is 40 x 64 px" in err


def test_the_command_refuses_presses_without_a_background(tmp_path, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(2):
        cv2.imwrite(str(folder / f"press_{i}.png"), np.zeros((48, 64, 3), np.uint8))
    status, err = _calibrate(capsys, "--presses", str(folder))
    assert status == 2 and "no background (no-contact frame): pass --background FILE" in err
    status, err = _calibrate(capsys, "--presses", str(folder), "--background", str(tmp_path / "absent.png"))
    assert status == 2 and "absent.png: no such background" in err


def test_the_command_refuses_a_ball_too_small_for_the_imprints(tmp_path, capsys):
    path = synthetic_presses(tmp_path)
    status = cli.main(["gelsight", "calibrate", "--presses", str(path), "--ball-radius", "0.0008",
                       "--mm-per-px", str(MM_PER_PX), "--out", str(tmp_path / "s.yaml")])
    err = capsys.readouterr().err
    assert status == 2 and "cannot have made them" in err and not (tmp_path / "s.yaml").exists()


def test_the_report_embeds_the_calibration_comparison_only_when_it_was_run(tmp_path):
    from studies.reproduction import report

    assert "studies/gelsight_calibration.py --presses" in "\n".join(report.gelsight_calibration_section(tmp_path))
    folder = tmp_path / report.GELSIGHT_CALIBRATION_DIR
    folder.mkdir()
    (folder / "calibration.md").write_text("| images | RMSE |\n")
    (folder / "calibration.png").write_bytes(b"")
    text = "\n".join(report.gelsight_calibration_section(tmp_path))
    assert "| images | RMSE |" in text and "gelsight-calibration/calibration.png" in text


def test_the_calibrated_named_sensor_loads_at_the_scenario_image_size_and_records_its_version():
    from drake_grasp.scenario import GelSightConfig

    gel = GelSightConfig(optics=OpticsConfig().with_resolution(48, 64), sensor="taxim-ball-4mm")
    optics = gel.resolved_optics()
    assert (optics.height_px, optics.width_px) == (48, 64) and not optics.hand_set_pipeline
    assert sensor_models.current([gel.sensor])["gelsight_optics"] == "2-calibrated-taxim-ball-4mm"
    assert GelSightConfig(optics=optics).resolved_optics() is optics  # "hand-set" takes optics as given
