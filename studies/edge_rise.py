"""How wide is the edge of a ball's imprint? Simulated GelSight against real presses (issue 14).

    python studies/edge_rise.py [--real dataPack.npz] [--depths 0.5,1,1.5,2] [--size 240,320]

The yardstick is the public set of 49 presses of a 4 mm ball (radius 2 mm) on a GelSight, with
its no-contact frame `f0`, hand-annotated centres and a scale of 0.1245 mm/px (ObjectFolder's
`calibs/dataPack.npz`, CC BY 4.0, Gao et al.; the data from Si and Yuan's Taxim; the project does
not ship it: docs/contact-model.md, "Elastomer spreading", says where to get it).

The measure, the same for both (drake_grasp/gelsight/presses.py, which also loads the press
file): the difference image's magnitude (the sum over channels of |frame - no-contact frame|, DN)
is averaged over rings of one pixel about the imprint's centre, the far field (the median beyond
2.5 ball radii) is subtracted, and the edge rise is the radial distance over which that profile
falls from 90% to 10% of its peak, taking the outermost crossings (mm). A sharp step has a rise
of about one pixel; a gel that spreads its deformation (a thick, soft layer) shows a wide one.
The simulated ball is the project's probe scene (`drake_grasp/gelsight/probe.py`) pressed to
each of `--depths` mm, rendered at `--size`; the real presses are not depth-labelled, so the
table gives the simulated rise at several depths.
"""

import argparse
import sys

import numpy as np

from drake_grasp.gelsight.presses import (  # noqa: F401 (radial_profile: tests)
    edge_rise_mm,
    imprint_centre_px,
    load_presses,
    magnitude,
    radial_profile,
)

BALL_RADIUS_M = 0.002
REAL_MM_PER_PX = 0.1245


def real_rises(path) -> np.ndarray:
    presses = load_presses(path)
    centres = presses.centres_px
    if centres is None:
        centres = [imprint_centre_px(magnitude(img, presses.background)) for img in presses.images]
    far = 2.5 * BALL_RADIUS_M * 1e3
    out = []
    for img, (cx, cy) in zip(presses.images, centres):
        r, p = radial_profile(magnitude(img, presses.background), (cx, cy), REAL_MM_PER_PX)
        out.append(edge_rise_mm(r, p, far))
    return np.array(out)


def simulated_rise(depth_m: float, size) -> dict:
    from drake_grasp.gelsight import pad
    from drake_grasp.gelsight.optics import OpticsConfig
    from drake_grasp.gelsight.probe import ProbeSpec, build_probe_scene

    scene = build_probe_scene(probe=ProbeSpec("sphere", BALL_RADIUS_M, 2.5e-4, None, None),
                              optics=OpticsConfig().with_resolution(*size), seed=0, side="left")
    scene.set_depth(depth_m)
    frame = scene.sensor.frame(scene.sensor_context)
    no_contact = scene.sensor.renderer(0).no_contact_image(0)
    mm_per_px = pad.FACE_LENGTH_M * 1e3 / size[1]
    diff = magnitude(frame.rgb, no_contact)
    weights = frame.pressure_pa.astype(float)
    if not weights.sum() > 0:
        raise ValueError(f"the ball pressed {depth_m * 1e3:.2f} mm makes no contact")
    y, x = np.mgrid[0:size[0], 0:size[1]]
    centre = ((x + 0.5) * weights).sum() / weights.sum(), ((y + 0.5) * weights).sum() / weights.sum()
    r, p = radial_profile(diff, centre, mm_per_px)
    return {"depth_mm": depth_m * 1e3, "force_n": frame.normal_force_n,
            "contact_radius_mm": float(np.sqrt(frame.contact_area_m2 / np.pi) * 1e3),
            "rise_mm": edge_rise_mm(r, p, 2.5 * BALL_RADIUS_M * 1e3), "mm_per_px": mm_per_px}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--real", help="the real presses (dataPack.npz with f0, imgs, touch_center)")
    parser.add_argument("--depths", default="0.5,1,1.5,2", help="simulated press depths, mm")
    parser.add_argument("--size", default="240,320", help="simulated image height,width (px)")
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.split(","))
    if args.real:
        rises = real_rises(args.real)
        ok = rises[np.isfinite(rises)]
        print(f"real: {len(ok)} of {len(rises)} presses, edge rise median {np.median(ok):.2f} mm "
              f"(10-90% of presses {np.percentile(ok, 10):.2f}-{np.percentile(ok, 90):.2f} mm) "
              f"at {REAL_MM_PER_PX} mm/px")
    print("| depth mm | force N | contact radius mm | edge rise mm |")
    print("|---|---|---|---|")
    for depth in (float(v) * 1e-3 for v in args.depths.split(",")):
        s = simulated_rise(depth, size)
        print(f"| {s['depth_mm']:.2f} | {s['force_n']:.2f} | {s['contact_radius_mm']:.2f} | {s['rise_mm']:.2f} |")
    print(f"(simulated at {size[0]} x {size[1]}, {s['mm_per_px']:.4f} mm/px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
