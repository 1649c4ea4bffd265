"""`drake-grasp gelsight calibrate`: fit the GelSight renderer's optics to real presses of a ball.

    drake-grasp gelsight calibrate --presses FILE_OR_DIR --ball-radius M --mm-per-px X
        [--background FILE] [--hold-out-every K] --out sensor.yaml

The presses are an .npz laid out as ObjectFolder's `calibs/dataPack.npz` (imgs, f0, and
optionally touch_center, touch_radius) or a folder of images with --background
(drake_grasp/gelsight/presses.py). The fit is drake_grasp/gelsight/calibration.py's; it writes a
sensor file (the optics with units in comments) that a scenario selects, and prints each press's
residual. Every K-th press is held out of the fit and only its geometry is fitted, so its
residual tests the optics.
"""

import sys
import time
from pathlib import Path

from drake_grasp.commands import command_parser


def register(subparsers) -> None:
    group = command_parser(subparsers, "gelsight", summary="GelSight sensor tools (calibration to real presses)")
    sub = group.add_subparsers(dest="gelsight_command", required=True)
    group.subcommands = sub
    parser = command_parser(sub, "calibrate", summary="fit the renderer's optics to real presses of a ball",
                            description=__doc__.split("\n\n")[0], run=run_calibrate)
    parser.add_argument("--presses", required=True, help="an .npz of presses (imgs, f0, ...) or a folder of images")
    parser.add_argument("--ball-radius", type=float, required=True, help="the ball's radius, metres")
    parser.add_argument("--mm-per-px", type=float, required=True, help="the images' scale, millimetres per pixel")
    parser.add_argument("--background", help="the no-contact frame (an image or .npy; overrides the file's f0)")
    parser.add_argument("--hold-out-every", type=int, default=5,
                        help="hold out presses k-1, 2k-1, ... of the fit to test it (default 5; 1: fit all)")
    parser.add_argument("--max-evaluations", type=int, default=400,
                        help="a cap on each joint fit's cost evaluations (scipy's max_nfev, each with a "
                             "finite-difference Jacobian of the model; default 400); the fit stops on its "
                             "tolerance first, and says so")
    parser.add_argument("--restarts", type=int, default=3,
                        help="starts of the joint fit (calibration_fit.restart_starts; default 3): the "
                             "lowest cost is kept")
    parser.add_argument("--out", required=True, help="the sensor file to write (YAML)")


def run_calibrate(args) -> int:
    from drake_grasp.gelsight.calibration import calibrate
    from drake_grasp.gelsight.presses import load_presses
    from drake_grasp.gelsight.sensor_file import write_sensor

    if args.hold_out_every < 1:
        raise ValueError(f"--hold-out-every must be at least 1, got {args.hold_out_every}")
    if args.restarts < 1 or args.max_evaluations < 1:
        raise ValueError(f"--restarts and --max-evaluations must be at least 1, got {args.restarts} and "
                         f"{args.max_evaluations}")
    presses = load_presses(args.presses, args.background)
    started = time.time()

    def progress(message):
        print(f"[{time.time() - started:6.0f} s] {message}", file=sys.stderr, flush=True)

    result = calibrate(presses, ball_radius_m=args.ball_radius, mm_per_px=args.mm_per_px,
                       hold_out_every=args.hold_out_every, max_nfev=args.max_evaluations, restarts=args.restarts,
                       progress=progress)
    for line in result.table_lines(presses.names) + [""] + result.convergence_lines():
        print(line)
    header = result.file_header("`drake-grasp gelsight calibrate`", Path(args.presses).name, args.ball_radius,
                                args.mm_per_px)
    path = write_sensor(args.out, result.optics, header)
    print("\n".join(result.summary_lines()))
    print(f"wrote {path}")
    return 0
