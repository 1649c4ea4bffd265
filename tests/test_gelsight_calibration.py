"""`drake-grasp gelsight calibrate` on synthetic presses: rendered with known optics, fitted back;
and the refusals (wrong shapes, no background, a ball that cannot have made the imprints)."""

import dataclasses

import cv2
import numpy as np
import pytest

from drake_grasp import cli, sensor_models
from drake_grasp.gelsight import photometry, sensor_file
from drake_grasp.gelsight.calibration import calibrate
from drake_grasp.gelsight.calibration_fit import PressSet, field_values, near_saturation, restart_starts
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
# compressive camera response with a soft shoulder, wide spreading with a wider skirt and strong
# shadows.
TRUE = dataclasses.replace(
    OpticsConfig(), led_azimuths_deg=[10.0, 250.0, 130.0], led_elevations_deg=[12.0, 16.0, 20.0],
    response_exponent=0.7, response_white_dn=330.0, response_shoulder=0.08, surface_blur_m=4e-4,
    surface_tail_share=0.3, surface_tail_m=1.5e-3, shadow_strength=0.5, shadow_softness_m=2e-4, vignetting=0.2,
    noise_sigma_dn=0.0)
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
    result = calibrate(presses, ball_radius_m=BALL_M, mm_per_px=MM_PER_PX, hold_out_every=5, restarts=1,
                       fit_downsample=1, progress=lambda message: None)
    fitted = result.optics
    assert result.test_indices == [4]
    assert "counter-clockwise" in result.arrangement
    # It stopped on its tolerance, not on the cap, and each iteration lowered the cost.
    assert result.chosen.converged and result.chosen.evaluations < 400
    costs = [cost for _, cost in result.chosen.trace]
    assert len(costs) >= 3 and all(b <= a for a, b in zip(costs, costs[1:])) and costs[-1] < 0.01 * costs[0]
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
    assert abs(fitted.surface_tail_share - TRUE.surface_tail_share) < 0.1
    assert abs(fitted.surface_tail_m - TRUE.surface_tail_m) < 4e-4
    assert abs(fitted.response_shoulder - TRUE.response_shoulder) < 0.04
    # Every fitted field has a standard error from the Jacobian at the optimum (nan on a bound).
    errors = result.chosen.standard_errors
    assert set(errors) == set(field_values(fitted))
    assert all(e > 0 for name, e in errors.items() if not np.isnan(e)) and errors["response_exponent"] < 0.05


def test_restarts_keep_the_lowest_cost_and_say_where_each_stopped(tmp_path):
    presses = load_presses(synthetic_presses(tmp_path))
    result = calibrate(presses, ball_radius_m=BALL_M, mm_per_px=MM_PER_PX, hold_out_every=5, restarts=3,
                       max_nfev=4, fit_downsample=1, progress=lambda message: None)
    assert [fit.start for fit in sorted(result.fits, key=lambda f: f.start)] == sorted(
        name for name, _ in restart_starts(OpticsConfig()))
    assert [fit.cost for fit in result.fits] == sorted(fit.cost for fit in result.fits)
    assert field_values(result.optics) == field_values(result.chosen.optics)
    # Four evaluations cannot meet the tolerance: every fit says it stopped at the cap.
    assert not any(fit.converged for fit in result.fits)
    assert "the evaluation cap" in "\n".join(result.convergence_lines())


def test_the_camera_shoulder_rolls_off_to_255_and_inverts_and_zero_is_the_hard_clip():
    linear = np.linspace(0.0, 1500.0, 301, dtype=np.float32)
    hard = photometry.camera_response(linear, 0.8, 330.0)
    expected = (255.0 * np.clip(linear / np.float32(330.0), 0, 1) ** np.float32(0.8)).astype(np.float32)
    assert np.array_equal(hard, expected)
    soft = photometry.camera_response(linear, 0.8, 330.0, shoulder=0.1)
    assert np.all(np.diff(soft) >= 0) and np.all(np.diff(soft[soft < 250]) > 0)
    assert np.all(soft <= hard + 1e-3) and soft[-1] > 254.0
    assert np.allclose(soft[:20], hard[:20], atol=1e-3)  # dark pixels: the power law alone
    assert np.max(np.abs(photometry.camera_response(linear, 0.8, 330.0, shoulder=0.002) - hard)) < 1.0
    unsaturated = soft < photometry.SATURATED_DN
    back = photometry.inverse_response(soft[unsaturated], 0.8, 330.0, shoulder=0.1)
    assert np.allclose(back, linear[unsaturated], rtol=1e-3, atol=0.05)


def test_the_skirt_spreads_a_share_of_the_surface_wider_and_keeps_its_volume():
    surface = np.zeros((128, 128), np.float32)  # the skirt's std is 10 px: 6 of them to each border
    surface[60:68, 60:68] = 1e-3
    pixel = (1e-4, 1e-4)
    near = photometry.blur_surface(surface, 2e-4, pixel)
    assert np.array_equal(photometry.blur_surface(surface, 2e-4, pixel, 0.0, 1e-3), near)
    mixed = photometry.blur_surface(surface, 2e-4, pixel, 0.4, 1e-3)
    assert np.isclose(mixed.sum(), surface.sum(), rtol=1e-4)
    assert mixed[64, 64] < near[64, 64] and mixed[64, 82] > near[64, 82]


def test_the_clipped_share_term_is_zero_when_the_model_is_the_real_sensor(tmp_path):
    """The joint fit's clipped-share residuals vanish at the true optics and geometry and grow
    when the camera saturates earlier."""
    presses = load_presses(synthetic_presses(tmp_path, optics=dataclasses.replace(TRUE, response_white_dn=200.0)))
    model = BallPressModel(SHAPE, MM_PER_PX, BALL_M)
    centres = np.array([(x, y) for x, y, _ in PRESSES])
    zero = np.zeros((len(PRESSES), 3))
    data = PressSet.build(model, presses, range(len(PRESSES)), centres, zero)
    radii = np.sqrt(2 * BALL_M * np.array([d for *_, d in PRESSES])) * 1e3 / MM_PER_PX
    clipping = data.with_clipping(presses.images, centres, radii)
    assert clipping.clipped_shares.max() > 0.05  # the presses do saturate somewhere
    geometry = [(x, y, d) for x, y, d in PRESSES]
    sizes = clipping.residual_sizes()

    def clip_terms(optics):
        r = clipping.residuals(model.renderer(optics), geometry)
        starts = np.cumsum([0] + sizes)
        return np.array([r[s + 3 * (n // 4) : s + n].mean() for s, n in zip(starts, sizes)])

    truth = dataclasses.replace(TRUE, response_white_dn=200.0)
    assert np.abs(clip_terms(truth)).max() < 2.0  # the 8-bit rounding of the synthetic presses
    assert np.all(clip_terms(dataclasses.replace(truth, response_white_dn=150.0)) >= 0)
    assert clip_terms(dataclasses.replace(truth, response_white_dn=150.0)).mean() > 3.0
    assert near_saturation(np.array([[255, 0, 0], [254, 254, 254], [253, 10, 10], [100, 100, 100]])).tolist() == \
        [1.0, 0.5, 0.0, 0.0]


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


def test_the_held_out_comparison_finds_the_true_sensor_equal_to_its_own_presses(tmp_path):
    """studies/gelsight_calibration.py's measures, with the sensor that made the presses: each
    per-press measure is taken about the real press's centre for both images, so they agree."""
    from studies import gelsight_calibration as study
    from studies import gelsight_heldout as heldout

    presses = load_presses(synthetic_presses(tmp_path))
    true = dataclasses.replace(TRUE, noise_sigma_dn=0.0)
    results, _, _ = study.compare(presses, {"calibrated": true, "hand-set": OpticsConfig()}, ball_radius_m=BALL_M,
                                  mm_per_px=MM_PER_PX, held_out=range(len(PRESSES)))
    real, same = results["real"], results["sensors"]["calibrated"]
    assert max(same["rmse_dn"]) < 2.0
    np.testing.assert_allclose(same["edge_rise_mm"], real["edge_rise_mm"], rtol=0.05)
    np.testing.assert_allclose(same["clipped_share"], real["clipped_share"], atol=0.02)
    assert [row["holds"] for row in heldout.verdicts(results)] == [True] * 4


def test_the_converged_named_sensor_loads_and_records_its_own_version():
    optics = sensor_file.sensor_optics("taxim-ball-4mm-converged")
    assert optics.response_shoulder > 0 and optics.surface_tail_share > 0 and not optics.hand_set_pipeline
    assert optics != sensor_file.sensor_optics("taxim-ball-4mm")
    assert sensor_models.current(["taxim-ball-4mm-converged"])["gelsight_optics"] == \
        "3-calibrated-taxim-ball-4mm-converged"
