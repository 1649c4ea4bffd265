"""A calibrated GelSight against the hand-set one on real presses the fit did not see (issue 20).

    python studies/gelsight_calibration.py --presses dataPack.npz --ball-radius 0.002 --mm-per-px 0.1245 \\
        --sensor drake_grasp/gelsight/sensors/taxim_ball_4mm.yaml --out <study>/gelsight-calibration

The presses: ObjectFolder's `calibs/dataPack.npz` (CC BY 4.0, Gao et al.; the data from Si and
Yuan's Taxim), 49 presses of a 4 mm ball; the project does not ship it (docs/contact-model.md,
"Calibrated sensor", says where to get it). The held-out presses are those the calibration held
out (every --hold-out-every-th, drake_grasp/gelsight/calibration.py's split_presses). Each
sensor, the calibrated one (--sensor) and the hand-set one (OpticsConfig's defaults), renders
the ball on the real no-contact frame through the project's layer and renderer, with each
press's centre and depth fitted for that sensor (the same freedom for both). Every per-press measure
is taken about the same point for the real press and for each sensor's render of it: the real
press's centre (annotated, or measured when not given) and its contact disc (the annotated radius,
or the ball's): a radial profile about another point than the imprint's is wider, so measuring
each image about its own fitted centre would compare two different measures. In one run:
  - RMSE (DN) of the difference image (frame - no-contact frame) against the real one, all
    pixels within 2.5 ball radii of the centre, all channels;
  - the edge rise of studies/edge_rise.py (10-90% of the |difference| profile, mm), its crossings
    interpolated between rings (presses.edge_rise_mm's `interpolate`);
  - the clipped share: contact pixels (within the contact radius) at 255 in some channel;
  - the order of the R, G, B maxima around the imprint (calibration.colour_order);
  - the far field: spatial std (DN) of the difference beyond 3 ball radii (the calibrated
    sensor's with its noise model drawn; the hand-set one's frame and no-contact frame share
    their noise, so its difference is exactly zero there).
It writes calibration.md (the table), calibration.json and calibration.png: real, calibrated and
hand-set differences side by side at one scale, with their radial profiles. The study report
embeds them (studies/reproduction/report.py, `gelsight_calibration_section`).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from drake_grasp import storage
from drake_grasp.gelsight import calibration as cal
from drake_grasp.gelsight import photometry
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.presses import edge_rise_mm, load_presses, radial_profile
from drake_grasp.gelsight.sensor_file import load_sensor
from drake_grasp.gelsight.views import DIFFERENCE_GAIN
from studies import gelsight_heldout as heldout

FIGURE_PRESSES = 3  # rows of the figure: the first held-out presses
NOISE_SEED = 20  # the calibrated sensor's noise draws for the far-field figure (any fixed seed)


def fitted_renders(presses, optics, indices, ball_radius_m, mm_per_px, downsample=2):
    """{index: (camera DN (H, W, 3) float, centre (x, y) px, depth m)} with each press's
    geometry fitted for `optics` (on presses averaged over downsample pixels, as the calibration)."""
    coarse = cal.downsample(presses, downsample)
    model_c = cal.BallPressModel(coarse.background.shape[:2], mm_per_px * downsample, ball_radius_m)
    centres = cal.start_centres(coarse)
    offsets = cal.frame_offsets(presses, cal.start_centres(presses), cal.FAR_FROM_BALLS * ball_radius_m
                                / (mm_per_px * 1e-3))
    data = cal.PressSet.build(model_c, coarse, indices, centres, offsets)
    depth0 = cal.start_depth_m(coarse, ball_radius_m, mm_per_px * downsample, model_c)
    geometry = cal.fit_geometry(data, optics, centres[indices], [depth0] * len(indices))
    model = cal.BallPressModel(presses.background.shape[:2], mm_per_px, ball_radius_m)
    renderer = model.renderer(optics)
    out = {}
    for i, (cx, cy, depth) in zip(indices, geometry):
        centre = (cx * downsample, cy * downsample)
        out[i] = (model.render(renderer, centre, depth, presses.background), centre, float(depth))
    return out, offsets


def press_measures(diff, centre, contact_radius_px, ball_radius_m, mm_per_px, rendered=None):
    """Edge rise, clipped share and channel azimuths of one difference image (H, W, 3)."""
    far_mm = 2.5 * ball_radius_m * 1e3
    r, profile = radial_profile(np.abs(diff).sum(axis=2), centre, mm_per_px)
    h, w = diff.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    contact = np.hypot(x + 0.5 - centre[0], y + 0.5 - centre[1]) < contact_radius_px
    clipped = float((rendered[contact] >= 254.5).any(axis=1).mean()) if rendered is not None else float("nan")
    return {"edge_rise_mm": edge_rise_mm(r, profile, far_mm, interpolate=True), "clipped_share": clipped,
            "profile": (r, profile)}


def compare(presses, sensors: dict, *, ball_radius_m, mm_per_px, hold_out_every=5, held_out=None) -> dict:
    """Every measure of the module docstring for the real presses and each sensor {name: optics},
    on the presses held out (every hold_out_every-th, or the indices held_out)."""
    test = cal.split_presses(len(presses.images), hold_out_every)[1] if held_out is None else sorted(held_out)
    if not test:
        raise ValueError("no held-out presses: use --hold-out-every of 2 or more")
    real_centres = cal.start_centres(presses)
    ball_px = ball_radius_m * 1e3 / mm_per_px
    results = {"held_out": test, "sensors": {}}
    real_diff = presses.differences()
    offsets = cal.frame_offsets(presses, real_centres, cal.FAR_FROM_BALLS * ball_px)
    radii = presses.radii_px if presses.radii_px is not None else np.full(len(presses.images), ball_px)
    real = [press_measures(real_diff[i] - offsets[i], real_centres[i], radii[i], ball_radius_m, mm_per_px,
                           presses.images[i]) for i in test]
    azimuths = cal.channel_azimuths_deg(presses.subset(test), real_centres[test], ball_radius_m, mm_per_px)
    h, w = presses.background.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    far_std = [np.std(real_diff[i][np.hypot(x + 0.5 - real_centres[i][0], y + 0.5 - real_centres[i][1])
                                   > cal.FAR_FROM_BALLS * ball_px], axis=0) for i in test]
    results["real"] = {"edge_rise_mm": [m["edge_rise_mm"] for m in real],
                       "clipped_share": [m["clipped_share"] for m in real],
                       "colour_azimuths_deg": azimuths.tolist(), "colour_order": cal.colour_order(azimuths),
                       "far_std_dn": np.mean(far_std, axis=0).tolist()}
    profiles = {"real": {i: m["profile"] for i, m in zip(test, real)}}
    images = {"real": {i: real_diff[i] - offsets[i] for i in test}}
    for name, optics in sensors.items():
        renders, _ = fitted_renders(presses, optics, test, ball_radius_m, mm_per_px)
        rmse, measures, diffs = [], [], {}
        rng = np.random.default_rng(np.random.SeedSequence([NOISE_SEED]))
        far_sim = []
        for i in test:
            dn = renders[i][0]
            diff = dn - presses.background.astype(np.float32)
            near = np.hypot(x + 0.5 - real_centres[i][0], y + 0.5 - real_centres[i][1]) < cal.FIT_RADIUS_BALLS * ball_px
            rmse.append(float(np.sqrt(np.mean((diff[near] - images["real"][i][near]) ** 2))))
            # The real press's centre and contact disc for both: a profile about another point is wider.
            measures.append(press_measures(diff, real_centres[i], radii[i], ball_radius_m, mm_per_px, dn))
            diffs[i] = diff
            noise = photometry.structured_noise(
                rng, diff.shape, optics.noise_sigma_dn, optics.frame_offset_sigma_dn, optics.structured_noise_sigma_dn,
                optics.structured_noise_length_m / (mm_per_px * 1e-3)) if not optics.hand_set_pipeline else 0 * diff
            far_px = cal.FAR_FROM_BALLS * ball_px
            noise_free = np.hypot(x + 0.5 - real_centres[i][0], y + 0.5 - real_centres[i][1]) > far_px
            far_sim.append(np.std((diff + noise)[noise_free], axis=0))
        rendered_stack = np.stack([renders[i][0] for i in test])
        fake = presses.subset(test)
        fake.images = np.clip(np.rint(rendered_stack), 0, 255).astype(np.uint8)
        az = cal.channel_azimuths_deg(fake, real_centres[test], ball_radius_m, mm_per_px)
        results["sensors"][name] = {
            "rmse_dn": rmse, "edge_rise_mm": [m["edge_rise_mm"] for m in measures],
            "clipped_share": [m["clipped_share"] for m in measures], "depth_mm": [renders[i][2] * 1e3 for i in test],
            "colour_azimuths_deg": az.tolist(), "colour_order": cal.colour_order(az),
            "far_std_dn": np.mean(far_sim, axis=0).tolist()}
        profiles[name] = {i: m["profile"] for i, m in zip(test, measures)}
        images[name] = diffs
    return results, profiles, images


def table_lines(results: dict) -> list:
    def row(name, r):
        rmse = f"{np.mean(r['rmse_dn']):.1f}" if "rmse_dn" in r else "-"
        return (f"| {name} | {rmse} | {np.nanmedian(r['edge_rise_mm']):.2f} | {100 * np.mean(r['clipped_share']):.1f} "
                f"| {r['colour_order']} ({', '.join(f'{a:.0f}' for a in r['colour_azimuths_deg'])}) "
                f"| {', '.join(f'{s:.1f}' for s in r['far_std_dn'])} |")

    lines = [f"Held-out presses {results['held_out']} (R, G, B channels).", "",
             "| images | RMSE of the difference, DN | edge rise, mm (median) | contact pixels clipped, % "
             "| R, G, B maxima around the imprint (azimuth, deg) | far-field std R, G, B, DN |",
             "|---|---|---|---|---|---|", row("real", results["real"])]
    lines += [row(name, r) for name, r in results["sensors"].items()]
    return lines


def write_figure(path: Path, results: dict, profiles: dict, images: dict, mm_per_px: float) -> None:
    """Rows: the first held-out presses; columns: real, then each sensor's difference (x2 about
    128, one scale for all), then the |difference| radial profiles of all of them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(images)
    rows = results["held_out"][:FIGURE_PRESSES]
    fig, axes = plt.subplots(len(rows), len(names) + 1, figsize=(3.2 * (len(names) + 1), 2.6 * len(rows)),
                             squeeze=False)
    for row, i in zip(axes, rows):
        for ax, name in zip(row, names):
            shown = np.clip(128 + DIFFERENCE_GAIN * images[name][i], 0, 255).astype(np.uint8)
            h, w = shown.shape[:2]
            ax.imshow(shown, extent=(0, w * mm_per_px, h * mm_per_px, 0))
            ax.set_title(f"{name}, press {i}", fontsize=8)
            ax.tick_params(labelsize=6)
        for name in names:
            r, profile = profiles[name][i]
            row[-1].plot(r, profile, label=name)
        row[-1].set_xlim(0, 6)
        row[-1].set_xlabel("radius, mm", fontsize=7)
        row[-1].set_ylabel("mean |difference|, DN (sum of R, G, B)", fontsize=7)
        row[-1].tick_params(labelsize=6)
        row[-1].legend(fontsize=6)
    fig.suptitle("Difference images (128 + 2 x change, mm) of a 4 mm ball; data: ObjectFolder / Taxim, CC BY 4.0",
                 fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def parameter_lines(optics, jacobian_errors: dict, jackknife: dict | None) -> list:
    """Each fitted field: its value, the Jacobian's standard error and the folds' jackknife one."""
    lines = ["| fitted field | value | SE (Jacobian, a lower bound; nan: on a bound) "
             "| SE (leave-presses-out jackknife) |",
             "|---|---|---|---|"]
    for name, value in cal.field_values(optics).items():
        spread = f"{jackknife[name]:.4g}" if jackknife else "-"
        lines.append(f"| {name} | {value:.4g} | {jacobian_errors.get(name, float('nan')):.2g} | {spread} |")
    return lines


def fold_lines(folds: list) -> list:
    lines = ["| fold | held out | chosen start | cost | evaluations | stopped on |", "|---|---|---|---|---|---|"]
    lines += [f"| {k} | {f['held_out']} | {f['start']} | {f['cost']:.6g} | {f['evaluations']} | "
              f"{'tolerance' if f['converged'] else 'the evaluation cap'} |" for k, f in enumerate(folds)]
    return lines


def _fitted_sensor(args, presses, out: Path):
    """(optics, calibration or None): the --sensor file, or the calibration fitted here and written
    to out/sensor.yaml."""
    if args.sensor:
        return load_sensor(args.sensor), None
    from drake_grasp.gelsight.sensor_file import write_sensor

    fitted = cal.calibrate(presses, ball_radius_m=args.ball_radius, mm_per_px=args.mm_per_px,
                           hold_out_every=args.hold_out_every, restarts=args.restarts, progress=print)
    write_sensor(out / "sensor.yaml", fitted.optics,
                 fitted.file_header("`python studies/gelsight_calibration.py`", Path(args.presses).name,
                                    args.ball_radius, args.mm_per_px))
    return fitted.optics, fitted


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presses", required=True, help="the real presses (an .npz or a folder of images)")
    parser.add_argument("--background", help="the no-contact frame, when the presses do not carry it")
    parser.add_argument("--sensor", help="a calibrated sensor file (drake-grasp gelsight calibrate); default: "
                                         "fit one here, written to <out>/sensor.yaml")
    parser.add_argument("--ball-radius", type=float, default=0.002, help="metres (default 0.002)")
    parser.add_argument("--mm-per-px", type=float, default=0.1245, help="the images' scale (default 0.1245)")
    parser.add_argument("--hold-out-every", type=int, default=5, help="as given to the calibration (default 5)")
    parser.add_argument("--folds", type=int, default=5,
                        help="leave-presses-out cross-validation groups (default 5; 0: none)")
    parser.add_argument("--restarts", type=int, default=3, help="starts of each fit (default 3)")
    parser.add_argument("--out", required=True, help="folder for calibration.md, .json and .png")
    args = parser.parse_args(argv)
    presses = load_presses(args.presses, args.background)
    out = Path(args.out)
    optics, fitted = _fitted_sensor(args, presses, out)
    sensors = {heldout.SENSOR: optics, heldout.BASELINE: OpticsConfig()}
    results, profiles, images = compare(presses, sensors, ball_radius_m=args.ball_radius, mm_per_px=args.mm_per_px,
                                        hold_out_every=args.hold_out_every)
    source = f"`{args.sensor}`" if args.sensor else "fitted in this run (`sensor.yaml`)"
    lines = [f"Sensor {source} against the hand-set optics on {Path(args.presses).name}, measured by "
             f"`python studies/gelsight_calibration.py` (its docstring defines each column; "
             f"studies/gelsight_heldout.py each rule).", "", *table_lines(results), "",
             *heldout.verdict_lines(heldout.verdicts(results), f"Held-out rules on presses {results['held_out']}:")]
    results["verdicts"] = heldout.verdicts(results)
    if fitted is not None:
        lines += ["", "The fit from each start:", "", *fitted.convergence_lines()]
    jackknife = None
    if args.folds:
        cv = heldout.cross_validate(presses, compare, folds=args.folds, ball_radius_m=args.ball_radius,
                                    mm_per_px=args.mm_per_px, restarts=args.restarts, baseline=OpticsConfig())
        jackknife = cv["jackknife"]
        rows = heldout.verdicts(cv["pooled"])
        results["cross_validation"] = {"folds": cv["folds"], "verdicts": rows, "jackknife": jackknife}
        lines += ["", *heldout.verdict_lines(rows, f"Leave-presses-out cross-validation ({args.folds} folds, every "
                                                   f"press held out once, {len(cv['pooled']['held_out'])} presses):"),
                  "", *fold_lines(cv["folds"])]
    if fitted is not None:
        lines += ["", "Fitted optics and their uncertainty:", "",
                  *parameter_lines(optics, fitted.chosen.standard_errors, jackknife)]
    storage.write_text(out / "calibration.md", "\n".join(lines) + "\n")
    storage.write_text(out / "calibration.json", json.dumps(results, indent=2, default=_plain) + "\n")
    write_figure(out / "calibration.png", results, profiles, images, args.mm_per_px)
    print("\n".join(lines))
    print(f"wrote {out}/calibration.md, .json, .png")
    return 0


def _plain(value):
    """JSON for numpy scalars (the verdicts' flags)."""
    return value.item() if hasattr(value, "item") else str(value)


if __name__ == "__main__":
    sys.exit(main())
