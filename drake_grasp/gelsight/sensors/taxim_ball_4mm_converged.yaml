# GelSight sensor fitted by `drake-grasp gelsight calibrate` (drake_grasp/gelsight/calibration.py)
# on 2026-12-25: 49 presses in dataPack.npz, ball radius 0.002 m, 0.1245 mm/px,
# fitted on 40, held out [4, 9, 14, 19, 24, 29, 34, 39, 44]; LED start: azimuths of R, G, B measured on the fitted presses [2.0, 236.0, 118.0] deg (counter-clockwise).
# RMSE of the fit: 7.92 DN on the fitted presses, 8.39 DN held out; background 24.53 DN;
# noise: read 1.79 DN, frame offsets 1.16 DN, field 3.00 DN over 0.38 mm;
# joint fit from 3 starts, kept 'low LEDs, compressive camera' (cost 579500, 30 evaluations, stopped on its tolerance).
height_px: 240  # image rows (pixels), along y_S; the real sensor has 960
width_px: 320  # image columns (pixels), along x_S; the real sensor has 1280
led_azimuths_deg: [2.84432, 241.973, 114.428]  # LED directions seen from the face centre (degrees, from +x_S towards +y_S).
led_elevation_deg: 14.0  # LED elevation above the skin plane, seen from the face centre (degrees)
led_distance_m: 0.03  # horizontal distance of each LED from the face centre (metres)
led_diffuser_radius_m: 0.025  # softens the 1/r^2 near-field fall-off: 1/(r^2 + r0^2) (metres)
led_colours: [[0.723738, 0.04188, -0.477013], [0.120667, 0.537393, -0.5], [0.0615968, 0.0678302, 0.633144]]  # Colour each LED puts into the camera's (R, G, B) channels (dimensionless, rows = LEDs): mostly its own colour, with the crosstalk of real LED spectra and Bayer filters.
led_level_dn: 80.0  # DN that one LED adds to its own channel on the flat skin at the face centre (DN); the slopes of an imprint then brighten or darken that by the change in n . L.
ambient_dn: [38.7869, 48.6647, 167.643]  # Light scattered inside the sensor, per channel (DN).
vignetting: 0.565497  # fractional darkening at the image corners (dimensionless, radial r^2 law)
border_width_m: 0.0006  # width of the darker band where the gel meets its frame (metres)
border_darkening: 0.45  # fractional darkening at the very edge of that band (dimensionless)
hotspot_dn: 6.47749  # extra brightness of each LED's hot spot at the image border (DN)
hotspot_sigma_m: 0.00335861  # Gaussian std of a hot spot (metres)
led_gain_jitter: 0.12  # std of each LED's gain about 1 (dimensionless)
led_azimuth_jitter_deg: 4.0  # std of each LED's azimuth about its nominal (degrees)
tint_jitter: 0.05  # std of the skin's per-channel albedo about 1 (dimensionless)
blemish_count_mean: 6.0  # mean number of dust specks / bubbles / paint scratches per gel (count)
blemish_radius_range_m: [5.0e-05, 0.0004]  # Radii of blemishes (metres, min and max).
blemish_strength_max: 0.35  # largest fractional darkening (or brightening) of a blemish (dimensionless)
noise_sigma_dn: 1.78541  # mean per-pixel Gaussian read noise (DN); each gel draws its own about this
noise_sigma_jitter: 0.25  # relative std of a gel's noise level about noise_sigma_dn (dimensionless)
led_elevations_deg: [26.8135, 26.7509, 15.1256]  # Per-LED elevations (degrees, one per LED), overriding led_elevation_deg; empty: all share it.
response_exponent: 1.15563  # below 1 the camera compresses brightening, stretches darkening (dimensionless)
response_white_dn: 155.871  # linear level that saturates the camera (DN)
response_shoulder: 0.114633  # softness of the saturation (dimensionless; 0: a hard clip at 255)
surface_blur_m: 1.70796e-05  # Gaussian std of the spreading the fit adds to the bonded layer's (metres; 0: the layer's alone).
surface_tail_share: 0.526158  # A second, wider spreading that takes this share of the surface (dimensionless, 0-1; 0: none): the real imprint's faint skirt reaches twice the ball's radius (docs/contact-model.md).
surface_tail_m: 0.00213996  # Gaussian std of that wider spreading (metres)
image_blur_m: 0.000319721  # Gaussian std of the blur the optics add to the image itself (metres on the gel; 0: none): the light the skin sends back scatters in the elastomer and the camera is focused through it.
shadow_strength: 0.517188  # share of an LED's light a raised skin blocks behind it (dimensionless, 0-1)
shadow_softness_m: 1.00046e-05  # height over the light ray at which a shadow is full (metres)
frame_offset_sigma_dn: 1.16324  # std of one frame's uniform shift per channel (DN)
structured_noise_sigma_dn: 2.99763  # std of a smooth random field added to each frame (DN)
structured_noise_length_m: 0.000383658  # Gaussian correlation length of that field (metres)
