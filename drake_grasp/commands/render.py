"""`drake-grasp render`: press a probe into a simulated GelSight gel and write what it sees.

Writes three PNGs to --out: `<name>_raw.png` (the sensor image), `<name>_difference.png`
(128 + 2 (image - no-contact image), per channel, same noise so only the contact shows) and
`<name>_pressure.png` (pressure heat map, scaled to its maximum). --json prints the figures.

Sources of contact, one at a time: --probe (a rigid sphere, flat round punch, box edge or
textured plate) or --object ID (a catalog object, once drake_grasp.objects provides it).
--drag-m X then drags the pressed probe by X along x_S and draws the gel's markers, displaced by
its shear (drake_grasp/gelsight/markers.py, docs/gelsight_markers.md); without it nothing changes.
Data collection adds --trial DIR:INDEX to the same group (docs/decisions.md, "Data collection").
"""

import json
from pathlib import Path

import cv2
import numpy as np

from drake_grasp.commands import command_parser
from drake_grasp.commands.options import add_option
from drake_grasp.locking import output_lock

# What the commands run is imported inside them: the CLI imports every command module to build
# its parser, and `drake-grasp --help` should not wait for pydrake and the object library.

PROBES = ("sphere", "cylinder", "box-edge", "textured-plate")


def register(subparsers) -> None:
    parser = command_parser(subparsers, "render",
        summary="press a probe into a GelSight gel and write the tactile images",
        description=__doc__.split("\n\n")[0], run=run_render)
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--probe", choices=PROBES, help="rigid probe shape (default: sphere)")
    source.add_argument("--object", metavar="ID", help="catalog object id: presses the face it rests on")
    source.add_argument("--trial", metavar="DIR:INDEX",
                        help="all images of one collected trial, and its Ta/Tb/Tc chronology sheet")
    parser.add_argument("--radius", type=float, default=0.005,
                        help="probe radius / box half-width, metres (default 0.005)")
    press = parser.add_mutually_exclusive_group()
    press.add_argument("--depth", type=float,
                       help="depth of the probe's lowest point below the face, metres (default 0.0005)")
    press.add_argument("--force", type=float, help="normal force to press with, newtons (depth found by bisection)")
    parser.add_argument("--drag-m", type=float, default=None,
                        help="after pressing, drag the probe by this many metres along x_S (negative: -x_S) and "
                             "draw the gel's markers, displaced by its shear (the published grid when the sensor "
                             "has none; 0: markers at rest). Default: no drag, no markers")
    parser.add_argument("--resolution-hint", type=float, default=0.0005, help="probe surface mesh edge length, metres")
    parser.add_argument("--texture-period", type=float, default=1e-3, help="textured-plate ridge period, metres")
    parser.add_argument("--texture-amplitude", type=float, default=1e-4, help="textured-plate ridge height, metres")
    parser.add_argument("--side", choices=("left", "right"), default="left", help="which fingertip's gel")
    add_option(parser, "seed", help="sensor seed (gel instances derive from it)")
    parser.add_argument("--generation", type=int, default=0, help="gel replacements so far (a new gel instance each)")
    parser.add_argument("--snapshot", type=int, default=0, help="snapshot index (selects the noise stream)")
    parser.add_argument("--size", default="240x320",
                        help="image rows x columns (default 240x320; the real sensor is 960x1280)")
    add_option(parser, "out", required=False, default="out/render", help="directory for the PNGs (created)")
    add_option(parser, "json", help="print the results as JSON")


def run_render(args) -> int:
    if args.trial is not None:
        return _render_trial(args)
    if args.object is not None:
        return _render_object(args)
    result = render_probe(
        probe=args.probe or "sphere",
        radius_m=args.radius,
        resolution_hint_m=args.resolution_hint,
        texture_period_m=args.texture_period,
        texture_amplitude_m=args.texture_amplitude,
        **_common(args),
    )
    return _report(args, result)


def _render_trial(args) -> int:
    from drake_grasp.collection.figures import parse_trial_argument, render_trial

    directory, index = parse_trial_argument(args.trial)
    files = render_trial(directory, index, Path(args.out))
    if args.json:
        print(json.dumps({"trial": index, "files": files}, indent=2))
    else:
        for path in files:
            print(f"wrote {path}")
    return 0


def _common(args) -> dict:
    """Options every contact source shares."""
    return dict(
        depth_m=args.depth,
        force_n=args.force,
        side=args.side,
        seed=args.seed,
        generation=args.generation,
        snapshot=args.snapshot,
        size=_parse_size(args.size),
        out_dir=Path(args.out),
        drag_m=args.drag_m,
    )


def _report(args, result: dict) -> int:
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(
            f"{result['probe']} pressed {result['depth_m'] * 1e3:.3f} mm: force {result['normal_force_n']:.3f} N, "
            f"contact area {result['contact_area_m2'] * 1e6:.2f} mm^2, max indentation "
            f"{result['max_indentation_m'] * 1e3:.3f} mm"
        )
        if "drag_m" in result:
            print(
                f"dragged {result['drag_m'] * 1e3:.3f} mm: tangential force {result['tangential_force_n'][0]:.3f} N "
                f"(sliding {result['drake_sliding_force_n'][0]:.3f} N), stick fraction {result['stick_fraction']:.2f}, "
                f"markers imply {result['marker_implied_force_n'][0]:.3f} N, largest marker displacement "
                f"{result['max_marker_displacement_m'] * 1e3:.3f} mm"
            )
        for path in result["files"]:
            print(f"wrote {path}")
    return 0


def render_probe(
    *,
    probe="sphere",
    radius_m=0.005,
    depth_m=None,
    force_n=None,
    resolution_hint_m=0.0005,
    texture_period_m=1e-3,
    texture_amplitude_m=1e-4,
    side="left",
    seed=0,
    generation=0,
    snapshot=0,
    size=(240, 320),
    out_dir=Path("out/render"),
    object_model=None,
    drag_m=None,
    markers=None,
) -> dict:
    """Build the probe scene, press, write the PNGs and return the figures (SI units).

    drag_m: drag the pressed probe by this many metres along x_S and draw the gel's markers,
    displaced by its shear; markers: the gelsight.markers.MarkerPattern to draw (default: the
    sensor's, else the published grid). With neither, the images are the sensor's own."""
    from drake_grasp.gelsight.optics import OpticsConfig
    from drake_grasp.gelsight.probe import build_probe_scene

    _check_depth(depth_m)
    if drag_m is not None and not np.isfinite(drag_m):
        raise ValueError(f"--drag-m must be a finite number of metres, got {drag_m}")
    spec = _probe_spec(probe, radius_m, resolution_hint_m, texture_period_m, texture_amplitude_m, object_model)
    optics = OpticsConfig().with_resolution(*size)
    scene = build_probe_scene(probe=spec, optics=optics, seed=seed, side=side)
    depth_m, frame, no_contact = _press(scene, depth_m, force_n, generation, snapshot)
    marker_figures = {}
    if drag_m is not None or markers is not None:
        from drake_grasp.gelsight.markers import drag_markers

        frame, no_contact, marker_figures = drag_markers(scene, frame, no_contact, drag_m or 0.0,
                                                          _marker_pattern(markers, optics))
    name = f"{probe if object_model is None else object_model.object_id}_{side}"
    files = _write_pngs(Path(out_dir), name, frame, no_contact)
    result = {
        "probe": probe,
        **({"object_id": object_model.object_id} if object_model is not None else {"radius_m": radius_m}),
        "depth_m": float(depth_m),
        "side": side,
        "seed": seed,
        "generation": generation,
        "size": list(size),
        **_frame_figures(frame, size),
        **marker_figures,
        "files": files,
    }
    if probe in ("sphere", "cylinder"):
        result["contact_radius_m"] = float(np.sqrt(frame.contact_area_m2 / np.pi))
    if probe == "sphere":
        result["expected_contact_radius_m"] = float(np.sqrt(max(2 * radius_m * depth_m - depth_m**2, 0.0)))
    return result


def _check_depth(depth_m) -> None:
    from drake_grasp.gelsight import pad

    if depth_m is not None and not 0 < depth_m < pad.GEL_THICKNESS_M:
        raise ValueError(f"--depth must be in (0, {pad.GEL_THICKNESS_M}) m (the gel thickness), got {depth_m}")


def _probe_spec(probe, radius_m, resolution_hint_m, texture_period_m, texture_amplitude_m, object_model):
    """The ProbeSpec of the options: a textured plate carries ridges along x of the given period and height."""
    from drake_grasp.gelsight.probe import ProbeSpec
    from drake_grasp.gelsight.texture import SurfaceTexture

    texture = None
    if probe == "textured-plate":
        texture = SurfaceTexture("ridges", texture_period_m, texture_amplitude_m, direction=(1.0, 0.0, 0.0))
    return ProbeSpec(probe, radius_m, resolution_hint_m, texture, object_model)


def _press(scene, depth_m, force_n, generation, snapshot):
    """(depth, frame, no-contact image): the probe pressed to depth_m, or with force_n (default 0.5 mm)."""
    sensor, context = scene.sensor, scene.sensor_context
    sensor.set_gel_generation(context, generation)
    sensor.set_snapshot_index(context, snapshot)
    if force_n is not None:
        depth_m = scene.find_depth_for_force(force_n)
    elif depth_m is None:
        depth_m = 5e-4
    scene.set_depth(depth_m)
    frame = sensor.frame(context)
    return depth_m, frame, sensor.renderer(generation).no_contact_image(snapshot)


def _marker_pattern(markers, optics):
    """The pattern to draw: the one given, else the sensor's, else the published grid."""
    from drake_grasp.gelsight.markers import MarkerPattern

    return markers or MarkerPattern.from_sensor_parameters(optics) or MarkerPattern()


def _frame_figures(frame, size) -> dict:
    """The frame's contact figures (SI units), the pressure integrated over the face's pixels."""
    from drake_grasp.gelsight import pad

    pixel_area = (pad.FACE_LENGTH_M / size[1]) * (pad.FACE_WIDTH_M / size[0])
    return {
        "contact_area_m2": frame.contact_area_m2,
        "normal_force_n": frame.normal_force_n,
        "pressure_integral_n": float(frame.pressure_pa.sum(dtype=float) * pixel_area),
        "max_pressure_pa": float(frame.pressure_pa.max()),
        "max_indentation_m": float(frame.indentation_m.max()),
    }


def _write_pngs(out_dir: Path, name: str, frame, no_contact) -> list:
    from drake_grasp.gelsight.views import tactile_views

    files = []
    with output_lock(out_dir, "render"):  # one writer per folder, as collect (drake_grasp/locking.py)
        for suffix, image_bgr in tactile_views(frame.rgb, no_contact, frame.pressure_pa).items():
            path = out_dir / f"{name}_{suffix}.png"
            if not cv2.imwrite(str(path), image_bgr):
                raise RuntimeError(f"could not write {path}")
            files.append(str(path))
    return files


def _render_object(args) -> int:
    try:
        from drake_grasp.objects import load_object_model
    except ImportError:
        raise ValueError("--object is not available yet: drake_grasp.objects does not provide "
                         "load_object_model(); use --probe") from None
    return _report(args, render_probe(probe="object", object_model=load_object_model(args.object), **_common(args)))


def _parse_size(text: str):
    try:
        rows, cols = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size must look like 240x320, got {text!r}") from None
    if rows < 8 or cols < 8:
        raise ValueError(f"--size must be at least 8x8, got {text!r}")
    return rows, cols
