"""The marker field of a drag (issue 30, item 4): a sphere pressed into the gel and dragged
sideways by growing amounts, its markers displaced by the gel's shear.

    python studies/gelsight_marker_drag.py --out <study>/gelsight-markers

Each drag is what `drake-grasp render --probe sphere --radius R --depth D --drag-m X` computes
(drake_grasp/gelsight/markers.py drag_markers, docs/gelsight_markers.md: Drake's sliding friction
bounds the traction, the gel's layer gives the partial slip and the markers' displacements). It writes
markers.md (per drag: the traction the model carries, the force the markers imply, Drake's
sliding friction, the stuck share of the contact, the largest marker displacement),
markers.json and markers.png: the raw images with the displaced dots at three drags, the
difference against the frame with the dots at rest, and the forces against the drag. The study
report embeds them when this folder is there (studies/reproduction/report.py).
"""

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from drake_grasp import storage

DRAGS_M = (0.0, 5e-5, 1e-4, 2e-4, 4e-4, 8e-4)  # from rest to a full slide of a 5 mm ball pressed 0.5 mm
SHOWN_DRAGS_M = (0.0, 2e-4, 8e-4)  # the figure's image columns
IMAGE_SIZE = (240, 320)  # drake-grasp render's default
RESOLUTION_HINT_M = 5e-4  # drake-grasp render's default for the probe's mesh


def measure(drags_m, radius_m: float, depth_m: float, size=IMAGE_SIZE) -> list:
    """[{drag_m, the marker figures of `drake-grasp render --drag-m` (gelsight.markers.drag_markers),
    raw and difference images (RGB)}] for each drag of one ball pressed depth_m deep."""
    from drake_grasp.gelsight.markers import MarkerPattern, drag_markers
    from drake_grasp.gelsight.optics import OpticsConfig
    from drake_grasp.gelsight.probe import ProbeSpec, build_probe_scene
    from drake_grasp.gelsight.views import tactile_views

    scene = build_probe_scene(probe=ProbeSpec("sphere", radius_m, RESOLUTION_HINT_M, None, None),
                              optics=OpticsConfig().with_resolution(*size), seed=0, side="left")
    scene.set_depth(depth_m)
    frame = scene.sensor.frame(scene.sensor_context)
    no_contact = scene.sensor.renderer(0).no_contact_image(0)
    rows = []
    for drag in drags_m:
        marked, rest, figures = drag_markers(scene, frame, no_contact, drag, MarkerPattern())
        views = tactile_views(marked.rgb, rest, marked.pressure_pa)
        rows.append({**figures, "normal_force_n": frame.normal_force_n,
                     "raw": cv2.cvtColor(views["raw"], cv2.COLOR_BGR2RGB),
                     "difference": cv2.cvtColor(views["difference"], cv2.COLOR_BGR2RGB)})
    return rows


def table_lines(rows: list) -> list:
    lines = ["| drag, mm | traction carried, N | markers imply, N | Drake's sliding friction, N | stuck share, % "
             "| largest marker shift, mm |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['drag_m'] * 1e3:.2f} | {r['tangential_force_n'][0]:.3f} "
                     f"| {r['marker_implied_force_n'][0]:.3f} | {r['drake_sliding_force_n'][0]:.3f} "
                     f"| {100 * r['stick_fraction']:.0f} "
                     f"| {r['max_marker_displacement_m'] * 1e3:.3f} |")
    return lines


def write_figure(path: Path, rows: list, radius_m: float = 0.005, depth_m: float = 5e-4) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [r for r in rows if any(np.isclose(r["drag_m"], d) for d in SHOWN_DRAGS_M)]
    fig, axes = plt.subplots(2, len(shown) + 1, figsize=(3.2 * (len(shown) + 1), 5.2), squeeze=False)
    for k, r in enumerate(shown):
        for row, key in ((0, "raw"), (1, "difference")):
            axes[row][k].imshow(r[key])
            axes[row][k].set_title(f"{key}, drag {r['drag_m'] * 1e3:.1f} mm", fontsize=8)
            axes[row][k].axis("off")
    drags = [r["drag_m"] * 1e3 for r in rows]
    ax = axes[0][-1]
    ax.plot(drags, [r["tangential_force_n"][0] for r in rows], "o-", label="traction carried")
    ax.plot(drags, [r["marker_implied_force_n"][0] for r in rows], "s--", label="markers imply")
    ax.plot(drags, [r["drake_sliding_force_n"][0] for r in rows], ":", label="Drake's sliding friction")
    ax.set_xlabel("drag, mm", fontsize=7)
    ax.set_ylabel("force along the drag, N", fontsize=7)
    ax.legend(fontsize=6)
    ax.tick_params(labelsize=6)
    ax = axes[1][-1]
    ax.plot(drags, [100 * r["stick_fraction"] for r in rows], "o-")
    ax.set_xlabel("drag, mm", fontsize=7)
    ax.set_ylabel("stuck share of the contact, %", fontsize=7)
    ax.tick_params(labelsize=6)
    fig.suptitle(f"A ball of radius {radius_m * 1e3:g} mm pressed {depth_m * 1e3:g} mm into the gel and dragged along "
                 f"+x: markers displaced by the shear", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--radius", type=float, default=0.005, help="the ball's radius, metres (default 0.005)")
    parser.add_argument("--depth", type=float, default=5e-4, help="how deep it is pressed, metres (default 5e-4)")
    parser.add_argument("--out", required=True, help="folder for markers.md, .json and .png")
    args = parser.parse_args(argv)
    out = Path(args.out)
    rows = measure(DRAGS_M, args.radius, args.depth)
    lines = [f"A sphere of radius {args.radius * 1e3:.1f} mm pressed {args.depth * 1e3:.2f} mm and dragged along +x_S, "
             f"measured by `python studies/gelsight_marker_drag.py` (docs/gelsight_markers.md says what each column "
             f"is):", "", *table_lines(rows)]
    storage.write_text(out / "markers.md", "\n".join(lines) + "\n")
    plain = [{k: v for k, v in r.items() if k not in ("raw", "difference")} for r in rows]
    storage.write_text(out / "markers.json", json.dumps(plain, indent=2) + "\n")
    write_figure(out / "markers.png", rows, args.radius, args.depth)
    print("\n".join(lines))
    print(f"wrote {out}/markers.md, .json, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
