"""The edge-rise measure of studies/edge_rise.py on profiles whose answer is known."""

import numpy as np

from studies.edge_rise import edge_rise_mm, radial_profile


def test_a_linear_ramp_rises_over_80_percent_of_its_width():
    r = np.arange(0, 10, 0.01) + 0.005
    profile = np.clip((3.0 - r) / 2.0, 0, 1) * 100 + 5  # flat to 1 mm, ramp to 3 mm, background 5
    assert abs(edge_rise_mm(r, profile, far_from_mm=5.0) - 1.6) < 0.02


def test_a_disc_image_has_an_edge_of_about_one_pixel_and_blurring_widens_it():
    from scipy import ndimage

    h = w = 121
    y, x = np.mgrid[0:h, 0:w]
    disc = (np.hypot(x + 0.5 - 60.5, y + 0.5 - 60.5) < 20).astype(float) * 100
    sharp = edge_rise_mm(*radial_profile(disc, (60.5, 60.5), 0.1), far_from_mm=4.0)
    blurred = edge_rise_mm(*radial_profile(ndimage.gaussian_filter(disc, 5), (60.5, 60.5), 0.1), far_from_mm=4.0)
    assert sharp <= 0.15
    # A disc edge blurred by a Gaussian of sigma 0.5 mm falls as Phi((R - r) / sigma): 90% to 10%
    # over 2 x 1.2816 sigma = 1.28 mm.
    assert 1.2 < blurred < 1.37


def test_interpolated_crossings_measure_a_ramp_finer_than_its_rings():
    """On rings 0.25 mm apart a ramp of 1.6 mm (10-90%) reads 1.5 mm from the rings alone and
    1.6 mm when the crossings are interpolated between them."""
    r = np.arange(0, 10, 0.25) + 0.125
    profile = np.clip((3.0 - r) / 2.0, 0, 1) * 100 + 5
    assert abs(edge_rise_mm(r, profile, far_from_mm=5.0) - 1.5) < 1e-9
    assert abs(edge_rise_mm(r, profile, far_from_mm=5.0, interpolate=True) - 1.6) < 1e-9
