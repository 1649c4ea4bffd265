# GelSight sensor fitted by `drake-grasp gelsight calibrate` (drake_grasp/gelsight/calibration.py)
# on 2026-12-22: 49 presses in dataPack.npz, ball radius 0.002 m, 0.1245 mm/px,
# fitted on 40, held out [4, 9, 14, 19, 24, 29, 34, 39, 44]; LED start: azimuths of R, G, B measured on the fitted presses [2.0, 236.0, 118.0] deg (counter-clockwise).
# RMSE of the fit: 9.70 DN on the fitted presses, 9.97 DN held out; background 16.35 DN;
# noise: read 1.78 DN, frame offsets 1.16 DN, field 2.98 DN over 0.39 mm.
height_px: 240  # image rows (pixels), along y_S; the real sensor has 960
width_px: 320  # image columns (pixels), along x_S; the real sensor has 1280
led_azimuths_deg: [3.40626, 242.018, 113.389]  # LED directions seen from the face centre (degrees, from +x_S towards +y_S).
led_elevation_deg: 14.0  # LED elevation above the skin plane, seen from the face centre (degrees)
led_distance_m: 0.03  # horizontal distance of each LED from the face centre (metres)
led_diffuser_radius_m: 0.025  # softens the 1/r^2 near-field fall-off: 1/(r^2 + r0^2) (metres)
led_colours: [[1.55515, 0.183751, -0.489702], [0.274849, 1.12187, -0.370613], [0.153738, 0.217733, 1.52302]]  # Colour each LED puts into the camera's (R, G, B) channels (dimensionless, rows = LEDs): mostly its own colour, with the crosstalk of real LED spectra and Bayer filters.
led_level_dn: 80.0  # DN that one LED adds to its own channel on the flat skin at the face centre (DN); the slopes of an imprint then brighten or darken that by the change in n . L.
ambient_dn: [28.3731, 40.1753, 191.416]  # Light scattered inside the sensor, per channel (DN).
vignetting: 0.400908  # fractional darkening at the image corners (dimensionless, radial r^2 law)
border_width_m: 0.0006  # width of the darker band where the gel meets its frame (metres)
border_darkening: 0.45  # fractional darkening at the very edge of that band (dimensionless)
hotspot_dn: 10.8083  # extra brightness of each LED's hot spot at the image border (DN)
hotspot_sigma_m: 0.00352517  # Gaussian std of a hot spot (metres)
led_gain_jitter: 0.12  # std of each LED's gain about 1 (dimensionless)
led_azimuth_jitter_deg: 4.0  # std of each LED's azimuth about its nominal (degrees)
tint_jitter: 0.05  # std of the skin's per-channel albedo about 1 (dimensionless)
blemish_count_mean: 6.0  # mean number of dust specks / bubbles / paint scratches per gel (count)
blemish_radius_range_m: [5.0e-05, 0.0004]  # Radii of blemishes (metres, min and max).
blemish_strength_max: 0.35  # largest fractional darkening (or brightening) of a blemish (dimensionless)
noise_sigma_dn: 1.78286  # mean per-pixel Gaussian read noise (DN); each gel draws its own about this
noise_sigma_jitter: 0.25  # relative std of a gel's noise level about noise_sigma_dn (dimensionless)
led_elevations_deg: [25.244, 22.8425, 15.4787]  # Per-LED elevations (degrees, one per LED), overriding led_elevation_deg; empty: all share it.
response_exponent: 0.857288  # below 1 the camera compresses brightening, stretches darkening (dimensionless)
response_white_dn: 331.158  # linear level that saturates the camera (DN)
surface_blur_m: 0.000962823  # Gaussian std of the spreading the fit adds to the bonded layer's (metres; 0: the layer's alone).
shadow_strength: 0.494689  # share of an LED's light a raised skin blocks behind it (dimensionless, 0-1)
shadow_softness_m: 1.00137e-05  # height over the light ray at which a shadow is full (metres)
frame_offset_sigma_dn: 1.16324  # std of one frame's uniform shift per channel (DN)
structured_noise_sigma_dn: 2.98077  # std of a smooth random field added to each frame (DN)
structured_noise_length_m: 0.000388561  # Gaussian correlation length of that field (metres)
