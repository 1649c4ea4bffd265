"""The GelSight renderer core and gel identities, without Drake."""

import dataclasses

import numpy as np
import pytest

from drake_grasp.gelsight.identity import make_gel_identity
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.renderer import GelSightRenderer

OPTICS = OpticsConfig().with_resolution(120, 160)


def spherical_cap(renderer, radius_m=0.005, depth_m=0.001, centre=(0.002, -0.001)):
    """Indentation (H, W) of a rigid sphere pressed depth_m into the face."""
    x, y = renderer._x, renderer._y
    rho2 = (x - centre[0]) ** 2 + (y - centre[1]) ** 2
    height = radius_m - np.sqrt(np.maximum(radius_m**2 - rho2, 0.0))  # sphere surface above its lowest point
    return np.where(rho2 < radius_m**2, np.maximum(depth_m - height, 0.0), 0.0).astype(np.float32)


def make_renderer(seed=0, side="left", generation=0, optics=OPTICS):
    return GelSightRenderer(optics, make_gel_identity(seed, side, generation, optics))


@pytest.fixture(scope="module")
def renderer():
    return make_renderer()


def test_no_contact_is_exactly_the_background(renderer):
    zeros = np.zeros(renderer.shape, np.float32)
    for snapshot in (0, 7):
        assert np.array_equal(renderer.render(zeros, snapshot), renderer.no_contact_image(snapshot))
    quiet = make_renderer(optics=dataclasses.replace(OPTICS, noise_sigma_dn=0.0))
    assert np.array_equal(quiet.render(zeros, 3), quiet.background)


def test_pixels_away_from_the_contact_are_untouched(renderer):
    image = renderer.render(spherical_cap(renderer, radius_m=0.002, depth_m=2e-4), 5)
    no_contact = renderer.no_contact_image(5)
    changed = np.argwhere(np.any(image != no_contact, axis=2))
    assert changed.size > 0
    # The cap has radius sqrt(2 R d) = 0.89 mm around (2, -1) mm; smoothing adds under 0.6 mm.
    x, y = renderer._x[changed[:, 0], changed[:, 1]], renderer._y[changed[:, 0], changed[:, 1]]
    assert np.max(np.hypot(x - 0.002, y + 0.001)) < 0.89e-3 + 0.6e-3


def test_same_seed_same_image_and_noise_follows_the_snapshot(renderer):
    cap = spherical_cap(renderer)
    again = make_renderer()
    assert np.array_equal(renderer.render(cap, 4), again.render(cap, 4))
    assert not np.array_equal(renderer.render(cap, 4), renderer.render(cap, 5))
    # Noise is the only difference between snapshots, at about the configured level.
    noise = renderer.no_contact_image(1).astype(float) - renderer.background
    assert 0.5 * renderer.identity.noise_sigma_dn < noise.std() < 1.5 * renderer.identity.noise_sigma_dn


def test_left_and_right_and_replacements_are_distinct_gels():
    left, right = make_gel_identity(0, "left"), make_gel_identity(0, "right")
    assert left != right
    assert make_gel_identity(0, "left") == left
    assert make_gel_identity(0, "left", generation=1) != left
    assert make_gel_identity(1, "left") != left
    images = {key: make_renderer(*key).background for key in [(0, "left", 0), (0, "right", 0), (0, "left", 1)]}
    for a, b in [((0, "left", 0), (0, "right", 0)), ((0, "left", 0), (0, "left", 1))]:
        assert np.abs(images[a].astype(int) - images[b]).mean() > 1.0


def test_imprint_slopes_take_the_colour_of_the_led_they_face(renderer):
    """The red LED sits at azimuth 90 deg (+y_S, the image bottom). The skin bulges towards the
    camera around an indenter, so the imprint's +y flank tilts towards that LED and reddens."""
    image = renderer.render(spherical_cap(renderer, centre=(0.0, 0.0)), 0).astype(float)
    difference = image - renderer.no_contact_image(0)
    rows, cols = renderer.shape
    top = difference[rows // 2 - 25 : rows // 2 - 15, cols // 2 - 3 : cols // 2 + 3].mean(axis=(0, 1))
    bottom = difference[rows // 2 + 15 : rows // 2 + 25, cols // 2 - 3 : cols // 2 + 3].mean(axis=(0, 1))
    assert bottom[0] > top[0] + 20
    assert np.argmax(bottom - top) == 0


def test_deeper_press_changes_more_pixels(renderer):
    shallow = renderer.render(spherical_cap(renderer, depth_m=2e-4), 0)
    deep = renderer.render(spherical_cap(renderer, depth_m=8e-4), 0)
    base = renderer.no_contact_image(0)
    assert np.count_nonzero(np.any(deep != base, axis=2)) > np.count_nonzero(np.any(shallow != base, axis=2))


def test_resolution_is_configurable():
    small = make_renderer(optics=OPTICS.with_resolution(30, 40))
    assert small.render(spherical_cap(small), 0).shape == (30, 40, 3)
    with pytest.raises(ValueError):
        small.render(np.zeros((31, 40), np.float32))
