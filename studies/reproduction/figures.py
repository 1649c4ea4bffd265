"""The study's figures from its dataset and tables (PNG files in the figures stage folder).

    gelsight_objects.png   Tb GelSight images (left sensor) of different training objects, each
                           beside its Tb - Ta difference: the paper's Figure 2
    chronology.png         one successful trial at Ta / Tb / Tc, camera and both sensors (Figure 4)
    objects_sheet.png      every catalogue object, rendered
    gelsight_panel.png     smooth and edged probes pressed with 10 N: raw, difference, pressure
    network_inputs.png     two successful and two failed trials' front RGB and depth at Ta and Tb,
                           as the camera networks read them (crop, resize, centre window)
    table1.png, table2.png the tables' bar plots (copied)
    success_within_k.png   each Table 2 scheme's share of trials that succeeded using at most k
                           closures, k = 1..cap (drake_grasp/selection/table2.py, `statistics`)
    reliability.png        Table 1's networks' reliability diagrams on the test objects, before
                           and after the calibration temperature (copied from table1/, which
                           draws it: training/table1_plots.py reliability_plot)
    success_vs_force.png, success_vs_height.png   grasp success binned over the collected F and z,
                           with binomial standard errors
"""

import json
import shutil
from pathlib import Path

import cv2
import numpy as np

from drake_grasp import storage
from drake_grasp.collection.figures import render_trial
from drake_grasp.dataset import Dataset
from drake_grasp.object_checks.sheet import contact_sheet, write_png
from drake_grasp.objects import find_object, list_objects
from drake_grasp.selection.table2 import read_statistics
from studies.network_inputs import network_input_figure
from studies.reproduction.sensor_panel import gelsight_panel
from training.config import Config

GALLERY_OBJECTS = 8
BINS = 6


def _label(image_bgr: np.ndarray, text: str) -> np.ndarray:
    out = image_bgr.copy()
    cv2.putText(out, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def _fit_height(image: np.ndarray, height: int) -> np.ndarray:
    h, w = image.shape[:2]
    return cv2.resize(image, (int(round(w * height / h)), height), interpolation=cv2.INTER_AREA)


def gallery_trials(dataset: Dataset, count: int = GALLERY_OBJECTS) -> list:
    """One valid trial per object, objects of as many different materials as there are, in order."""
    valid = dataset.column("valid").astype(bool)
    objects = dataset.column("object_id")
    chosen, materials, seen = [], set(), set()
    for prefer_new_material in (True, False):
        for index in np.flatnonzero(valid):
            object_id = str(objects[index])
            if object_id in seen:
                continue
            material = find_object(object_id).material
            if prefer_new_material and material in materials:
                continue
            chosen.append(int(index))
            seen.add(object_id)
            materials.add(material)
            if len(chosen) == count:
                return chosen
    return chosen


def gelsight_gallery(dataset: Dataset, path: Path, height: int = 150) -> list:
    tiles = []
    trials = gallery_trials(dataset)
    for index in trials:
        data = dataset.read(index, ["gelsight_left/ta", "gelsight_left/tb", "object_id"])
        object_id = data["object_id"].decode() if isinstance(data["object_id"], bytes) else str(data["object_id"])
        tb = data["gelsight_left/tb"].astype(np.int16)
        difference = np.clip(4 * np.abs(tb - data["gelsight_left/ta"].astype(np.int16)), 0, 255).astype(np.uint8)
        info = find_object(object_id)
        pair = np.hstack([_fit_height(tb.astype(np.uint8)[..., ::-1], height),
                          _fit_height(difference[..., ::-1], height)])
        tiles.append(_label(pair, f"{info.family} / {info.material}  (Tb, |Tb-Ta| x4)"))
    if not tiles:
        raise ValueError("no valid trials to show")
    width = max(t.shape[1] for t in tiles)
    tiles = [np.pad(t, ((0, 0), (0, width - t.shape[1]), (0, 0))) for t in tiles]
    if len(tiles) % 2:
        tiles.append(np.zeros_like(tiles[0]))
    grid = np.vstack([np.hstack(tiles[k:k + 2]) for k in range(0, len(tiles), 2)])
    storage.write_png(path, grid)
    return trials


def binned_success(values: np.ndarray, labels: np.ndarray, bins: int = BINS):
    """(bin centres, success rate, binomial standard error, count) over equal-width bins."""
    edges = np.linspace(values.min(), values.max(), bins + 1)
    which = np.clip(np.digitize(values, edges[1:-1]), 0, bins - 1)
    centres, rates, errors, counts = [], [], [], []
    for b in range(bins):
        mine = labels[which == b]
        if len(mine) == 0:
            continue
        p = float(mine.mean())
        centres.append(0.5 * (edges[b] + edges[b + 1]))
        rates.append(p)
        errors.append(float(np.sqrt(p * (1 - p) / len(mine))))
        counts.append(len(mine))
    return np.array(centres), np.array(rates), np.array(errors), np.array(counts)


def success_plot(values, labels, path: Path, *, xlabel: str, title: str) -> dict:
    # matplotlib, and its Agg backend for the whole process, only when a plot is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centres, rates, errors, counts = binned_success(values, labels)
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.errorbar(centres, 100 * rates, yerr=100 * errors, marker="o", capsize=3)
    for x, y, n in zip(centres, rates, counts):
        ax.annotate(f"n={n}", (x, 100 * y), textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("grasp success (%)")
    ax.set_ylim(0, 105)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return {"centres": centres.tolist(), "success": rates.tolist(), "stderr": errors.tolist(),
            "counts": counts.tolist()}


def success_within_plot(table2: dict, statistics: dict, path: Path) -> dict:
    """Success within k closures, one step curve per scheme; returns the curves (% of trials)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {row["scheme"]: row["label"] for row in table2["rows"]}
    k = np.arange(1, table2["max_attempts"] + 1)
    curves = {name: [100 * v for v in s["success_within_k"]] for name, s in statistics["schemes"].items()}
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    for name, curve in curves.items():
        ax.step(k, curve, where="post", label=labels[name])
    ax.set_xlabel("closures used, at most k")
    ax.set_ylabel("trials that succeeded (%)")
    ax.set_xlim(1, k[-1])
    ax.set_ylim(0, 105)
    trials = next(iter(statistics["schemes"].values()))["trials"]
    ax.set_title(f"success within k closures ({trials} trials per scheme)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return curves


def _copy(source, target: Path) -> None:
    with storage.replacing(target) as tmp:
        shutil.copyfile(source, tmp)


def write_figures(folder, data_dir, *, table1_dir, table2_dir) -> dict:
    folder = Path(folder)
    dataset = Dataset(data_dir)
    summary = {"gelsight_objects_trials": gelsight_gallery(dataset, folder / "gelsight_objects.png")}

    valid = dataset.column("valid").astype(bool)
    labels = dataset.column("label")
    successes = np.flatnonzero(valid & (labels == 1))
    chronology_trial = int(successes[0]) if len(successes) else int(np.flatnonzero(valid)[0])
    files = render_trial(data_dir, chronology_trial, folder / "trial")
    _copy(next(f for f in files if f.endswith("_chronology.png")), folder / "chronology.png")
    summary["chronology_trial"] = chronology_trial

    write_png(folder / "objects_sheet.png", contact_sheet(list_objects()))
    summary["gelsight_panel"] = gelsight_panel(folder / "gelsight_panel.png")
    # What the camera networks read, prepared with Table 1's own training config.
    table1_json = Path(table1_dir) / "table1.json"
    config = (Config.from_dict(json.loads(table1_json.read_text())["config"]) if table1_json.exists() else "cpu")
    shown = [int(i) for i in np.flatnonzero(valid & (labels == 1))[:2]] + \
        [int(i) for i in np.flatnonzero(valid & (labels == 0))[:2]]
    network_input_figure(data_dir, folder / "network_inputs.png", trials=shown, config=config)
    summary["network_inputs_trials"] = shown
    for table in (Path(table1_dir) / "table1.png", Path(table2_dir) / "table2.png"):
        _copy(table, folder / table.name)
    table2 = json.loads((Path(table2_dir) / "table2.json").read_text())
    success_within_plot(table2, read_statistics(table2, table2_dir), folder / "success_within_k.png")
    reliability = Path(table1_dir) / "reliability.png"  # drawn when Table 1 has a network row
    if reliability.is_file():
        _copy(reliability, folder / reliability.name)
    summary["reliability"] = reliability.is_file()

    theta = dataset.column("theta")[valid]
    y = (labels[valid] == 1).astype(float)
    summary["success_vs_force"] = success_plot(theta[:, 4], y, folder / "success_vs_force.png",
                                               xlabel="grip force F (N)",
                                               title=f"success against grip force ({len(y)} valid grasps)")
    summary["success_vs_height"] = success_plot(1000 * theta[:, 2], y, folder / "success_vs_height.png",
                                                xlabel="grasp height z above the table (mm)",
                                                title=f"success against grasp height ({len(y)} valid grasps)")
    return summary
