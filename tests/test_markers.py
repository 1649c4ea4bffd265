"""GelSight markers (drake_grasp/gelsight/markers.py): the gel's shear under a dragged probe, the
dots it moves, and the force the dots imply against the friction Drake reports.
docs/gelsight_markers.md states the model, the numbers these tests measured and the tolerances."""

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from drake_grasp import sensor_models
from drake_grasp.commands import render
from drake_grasp.gelsight import markers as mk
from drake_grasp.gelsight import pad
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.probe import ProbeSpec, build_probe_scene
from drake_grasp.gelsight.sensor_file import sensor_optics

SPEC = pad.PadSpec()
FACE = (SPEC.face_length_m, SPEC.face_width_m)
SHAPE = (240, 320)
PIXEL = (FACE[0] / SHAPE[1], FACE[1] / SHAPE[0])
SHEAR_MODULUS = SPEC.youngs_modulus_pa / (2 * (1 + SPEC.poisson_ratio))
COMBINED_FRICTION = pad.GEL_FRICTION  # the probe's 1.2 with the gel's 1.2: 2 mu1 mu2 / (mu1 + mu2)


@pytest.fixture(scope="module")
def press():
    """A 5 mm sphere pressed 0.5 mm into the gel, and Drake's force with it sliding along +x_S."""
    scene = build_probe_scene(probe=ProbeSpec("sphere", 0.005), optics=OpticsConfig())
    scene.set_depth(5e-4)
    frame = scene.sensor.frame(scene.sensor_context)
    sliding = scene.sliding_force_S([1.0, 0.0])
    return {"scene": scene, "frame": frame, "pressure": np.asarray(frame.pressure_pa, float),
            "sliding": sliding, "ratio": sliding[:2] / -sliding[2],
            "layer": mk.TangentialLayer.for_pad(SPEC, SHAPE, PIXEL), "pattern": mk.MarkerPattern()}


def _drag(press, drag_m):
    traction = mk.drag_traction(press["pressure"], drag_m, press["ratio"], press["layer"])
    return traction, mk.marker_displacements(press["pattern"], traction, press["layer"], FACE)


# ---- the default sensor and the pattern ----

def test_the_default_sensor_and_every_named_sensor_have_no_markers():
    assert mk.MarkerPattern.from_sensor_parameters(OpticsConfig()) is None
    for name in sensor_models.GELSIGHT_SENSORS:
        assert mk.MarkerPattern.from_sensor_parameters(sensor_optics(name)) is None, name

    class WithMarkers:  # what a sensor carrying the optional parameters reads as
        marker_spacing_m, marker_dot_radius_m = 2e-3, 4e-4

    assert mk.MarkerPattern.from_sensor_parameters(WithMarkers()) == mk.MarkerPattern(2e-3, 4e-4)


def test_the_grid_is_centred_on_the_face_at_its_spacing():
    pattern = mk.MarkerPattern()
    points = pattern.rest_positions_m(FACE)
    assert len(points) == int(FACE[0] // pattern.spacing_m) * int(FACE[1] // pattern.spacing_m)
    np.testing.assert_allclose(points.mean(axis=0), 0.0, atol=1e-12)
    assert np.all(np.abs(points) + pattern.dot_radius_m < np.array(FACE) / 2)
    assert np.diff(np.unique(points[:, 0])) == pytest.approx(pattern.spacing_m)
    with pytest.raises(ValueError, match="spacing_m"):
        mk.MarkerPattern(spacing_m=5e-4, dot_radius_m=3e-4)
    with pytest.raises(ValueError, match="darkness"):
        mk.MarkerPattern(darkness=1.5)


# ---- the layer ----

def test_shear_compliance_tends_to_the_thin_layer_and_the_half_space():
    t, nu = SPEC.thickness_m, SPEC.poisson_ratio
    thin_l, thin_t = mk.shear_compliance(1e-4 / t, t, SPEC.youngs_modulus_pa, nu)
    assert thin_l == pytest.approx(t / SHEAR_MODULUS, rel=1e-6) and thin_t == pytest.approx(t / SHEAR_MODULUS, rel=1e-6)
    k = 40.0 / t
    thick_l, thick_t = mk.shear_compliance(k, t, SPEC.youngs_modulus_pa, nu)
    assert thick_l == pytest.approx((1 - nu) / (SHEAR_MODULUS * k), rel=1e-9)  # Cerruti, along the load
    assert thick_t == pytest.approx(1 / (SHEAR_MODULUS * k), rel=1e-9)  # across it
    longitudinal, transverse = mk.shear_compliance(np.linspace(0, 100 / t, 5001), t, SPEC.youngs_modulus_pa, nu)
    for c in (longitudinal, transverse):  # the stiffest response is uniform shear
        assert c[0] == pytest.approx(t / SHEAR_MODULUS) and np.all(np.diff(c) <= 0)


def test_a_wide_uniform_traction_shears_the_layer_by_tau_t_over_g():
    # A 100 mm gel (33 thicknesses), 1 kPa over its central 60 mm: the middle is uniform shear.
    layer = mk.TangentialLayer((200, 200), (5e-4, 5e-4), SPEC.thickness_m, SPEC.youngs_modulus_pa, SPEC.poisson_ratio)
    traction = np.zeros((200, 200, 2))
    traction[40:160, 40:160, 1] = 1000.0
    u = layer.displacement(traction)
    assert u[100, 100, 1] == pytest.approx(1000.0 * SPEC.thickness_m / SHEAR_MODULUS, rel=0.01)
    assert abs(u[100, 100, 0]) < 1e-6 * u[100, 100, 1]


def test_zero_traction_gives_zero_displacement(press):
    traction, shift = _drag(press, [0.0, 0.0])
    assert not traction.any() and not shift.any()
    assert not press["layer"].displacement(np.zeros(SHAPE + (2,))).any()
    assert mk.stick_fraction(traction, press["pressure"], press["ratio"]) == 1.0


# ---- a sphere pressed and dragged ----

def test_drakes_friction_on_the_sliding_sphere_is_coulombs(press):
    # What drag_traction distributes by pressure: Drake's friction over its normal force, here
    # the combined mu less the regularisation (99.4% at the drag speed), plus the slopes' area.
    fx, fy, fz = press["sliding"]
    assert fx / -fz == pytest.approx(COMBINED_FRICTION, rel=0.05)
    assert abs(fy) < 1e-9 * fx


def test_marker_displacements_grow_with_the_tangential_force_and_point_along_it(press):
    centre = np.hypot(*press["pattern"].rest_positions_m(FACE).T) < 1e-3
    forces, shifts = [], []
    for drag in (5e-5, 2e-4, 6e-4, 3e-3):
        traction, shift = _drag(press, [drag, 0.0])
        forces.append(traction[..., 0].sum() * PIXEL[0] * PIXEL[1])
        shifts.append(np.abs(shift[:, 0]).mean())
        assert abs(np.degrees(np.arctan2(shift[:, 1].sum(), shift[:, 0].sum()))) < 0.01
        moving = np.hypot(*shift.T) > 0.05 * np.hypot(*shift.T).max()
        assert np.all(shift[moving, 0] > 0)
        if mk.stick_fraction(traction, press["pressure"], press["ratio"]) > 0.5:
            # Where the contact sticks the gel surface has followed the probe.
            np.testing.assert_allclose(shift[centre, 0], drag, rtol=0.02)
    assert np.all(np.diff(forces) > 0) and np.all(np.diff(shifts) > 0)
    assert forces[-1] <= 1.01 * press["sliding"][0]
    _, mirrored = _drag(press, [-2e-4, 0.0])
    _, forward = _drag(press, [2e-4, 0.0])
    np.testing.assert_allclose(mirrored, -forward, atol=1e-12)


def test_in_full_slip_the_markers_imply_the_friction_drake_reports(press):
    traction, shift = _drag(press, [3e-3, 0.0])
    drake = press["sliding"][0]
    assert mk.stick_fraction(traction, press["pressure"], press["ratio"]) == 0.0
    # The traction: Drake's friction spread by the rasterised pressure (measured +0.2%).
    assert traction[..., 0].sum() * PIXEL[0] * PIXEL[1] == pytest.approx(drake, rel=0.01)
    # The face's markers see all but the 4-5% of the field that lies beyond the 24 x 18 mm face
    # (measured -4.6%); only ever less.
    implied = mk.implied_tangential_force(shift, press["pattern"].spacing_m ** 2, press["layer"])
    assert 0.93 * drake < implied[0] < drake and abs(implied[1]) < 1e-6 * drake
    # On a gel three times as large, markers at the same spacing see it all (measured +0.2%).
    big_shape = (3 * SHAPE[0], 3 * SHAPE[1])
    big = mk.TangentialLayer.for_pad(SPEC, big_shape, PIXEL)
    wide = np.zeros(big_shape + (2,))
    wide[SHAPE[0]:2 * SHAPE[0], SHAPE[1]:2 * SHAPE[1]] = traction
    big_face = (3 * FACE[0], 3 * FACE[1])
    everywhere = mk.marker_displacements(press["pattern"], wide, big, big_face)
    assert mk.implied_tangential_force(everywhere, press["pattern"].spacing_m ** 2, big)[0] == pytest.approx(
        drake, rel=0.01)


# ---- rendering ----

def _near_any(points_m, reach_m, shape=SHAPE):
    """(H, W) bool: pixel centres within reach_m of any point."""
    h, w = shape
    x = (np.arange(w) + 0.5) * FACE[0] / w - FACE[0] / 2
    y = (np.arange(h) + 0.5) * FACE[1] / h - FACE[1] / 2
    gx, gy = np.meshgrid(x, y)
    near = np.zeros(shape, bool)
    for px, py in points_m:
        near |= np.hypot(gx - px, gy - py) <= reach_m
    return near


def test_markers_change_the_image_only_near_their_dots(press):
    pattern = press["pattern"]
    _, shift = _drag(press, [6e-4, 0.0])
    positions = pattern.rest_positions_m(FACE) + shift
    image = np.asarray(press["frame"].rgb)
    marked = mk.draw_markers(image, positions, pattern, FACE)
    changed = (marked != image).any(axis=2)
    assert changed.any() and not (changed & ~_near_any(positions, pattern.dot_radius_m + 1.5 * PIXEL[0])).any()
    # A dot's core passes 1 - darkness of the light (the real dots' 0.28).
    core = _near_any(positions, pattern.dot_radius_m - 1.5 * PIXEL[0])
    ratio = marked[core].astype(float).sum() / image[core].astype(float).sum()
    assert ratio == pytest.approx(1 - pattern.darkness, abs=0.01)
    assert (image == press["frame"].rgb).all()  # drawn on a copy


def test_render_probe_draws_markers_only_when_asked(tmp_path):
    common = dict(probe="sphere", depth_m=5e-4, size=(60, 80))
    plain = render.render_probe(out_dir=tmp_path / "plain", **common)
    assert not {"drag_m", "markers", "stick_fraction"} & set(plain)
    scene = build_probe_scene(probe=ProbeSpec("sphere", 0.005), optics=OpticsConfig().with_resolution(60, 80))
    scene.set_depth(5e-4)
    raw = cv2.imread(plain["files"][0])[..., ::-1]
    assert (raw == scene.sensor.frame(scene.sensor_context).rgb).all()  # the sensor's own image

    dragged = render.render_probe(out_dir=tmp_path / "dragged", drag_m=6e-4, **common)
    marked = cv2.imread(dragged["files"][0])[..., ::-1]
    pattern = mk.MarkerPattern()
    reach = pattern.dot_radius_m + dragged["max_marker_displacement_m"] + 1.5 * FACE[0] / 80
    changed = (marked != raw).any(axis=2)
    assert changed.any() and not (changed & ~_near_any(pattern.rest_positions_m(FACE), reach, (60, 80))).any()
    assert dragged["markers"]["count"] == len(pattern.rest_positions_m(FACE))
    assert 0 < dragged["tangential_force_n"][0] <= 1.01 * dragged["drake_sliding_force_n"][0]


def test_the_drag_option_of_drake_grasp_render(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="drake-grasp")
    render.register(parser.add_subparsers(dest="command", required=True))
    argv = ["render", "--probe", "sphere", "--depth", "0.0005", "--size", "60x80", "--out", str(tmp_path)]
    assert parser.parse_args(argv).drag_m is None
    args = parser.parse_args(argv + ["--drag-m", "-0.002", "--json"])
    assert args.func(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["drag_m"] == -0.002 and result["stick_fraction"] == 0.0  # slides: past the sliding drag
    assert result["tangential_force_n"][0] == pytest.approx(result["drake_sliding_force_n"][0], rel=0.02)
    assert result["drake_sliding_force_n"][0] < 0 and len(result["files"]) == 3
    assert all(Path(path).is_file() for path in result["files"])
    args = parser.parse_args(argv + ["--drag-m", "0.0002"])
    assert args.func(args) == 0
    assert "dragged 0.200 mm" in capsys.readouterr().out
    with pytest.raises(ValueError, match="--drag-m must be a finite"):
        render.render_probe(drag_m=float("nan"), out_dir=tmp_path)


def test_the_drag_study_measures_what_render_draws_and_the_force_grows_with_the_drag(tmp_path):
    """studies/gelsight_marker_drag.py computes each drag as `drake-grasp render --drag-m` does."""
    from drake_grasp.commands.render import render_probe
    from studies import gelsight_marker_drag as study

    drags = (0.0, 1e-4, 4e-4)
    rows = study.measure(drags, 0.005, 5e-4, size=(48, 64))
    rendered = render_probe(probe="sphere", radius_m=0.005, depth_m=5e-4, drag_m=4e-4, size=(48, 64),
                            out_dir=tmp_path)
    for key in ("tangential_force_n", "marker_implied_force_n", "drake_sliding_force_n", "stick_fraction"):
        np.testing.assert_allclose(rows[-1][key], rendered[key], rtol=1e-12, err_msg=key)
    carried = [row["tangential_force_n"][0] for row in rows]
    assert carried[0] == 0.0 and 0 < carried[1] < carried[2] < rows[-1]["drake_sliding_force_n"][0]
    study.write_figure(tmp_path / "markers.png", rows)
    assert (tmp_path / "markers.png").stat().st_size > 1000
