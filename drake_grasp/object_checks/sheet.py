"""A contact sheet: every object seen by the station's front (Kinect colour) camera, labelled.

Each object is placed alone at the middle of the workspace and rendered with the Kinect's pose
and field of view, at `scale` times the station's colour resolution; a window around the object
is cropped out and captioned with its id, material and mass.
"""

import copy

import cv2
import numpy as np

from drake_grasp import modalities, storage
from drake_grasp.object_checks.grasps import OBJECT_XY
from drake_grasp.objects.library import find_object
from drake_grasp.scenario import ObjectConfig, Scenario
from drake_grasp.station import build_station, np_image

TILE_PX = (200, 160)  # (width, height) of one object's crop
CAPTION_PX = 34
# Turned so that a mug's handle or a bracket's upright shows in profile, not end-on.
SHEET_YAW_RAD = np.deg2rad(35.0)


def _project(camera_config, p_W) -> np.ndarray:
    """Pixel (u, v) of world point p_W in a CameraConfig's colour image."""
    X_WC = camera_config.X_PB.GetDeterministicValue()
    p_C = X_WC.inverse().multiply(np.asarray(p_W, dtype=float))
    fx, fy = camera_config.focal_x(), camera_config.focal_y()
    cx, cy = camera_config.principal_point()
    return np.array([fx * p_C[0] / p_C[2] + cx, fy * p_C[1] / p_C[2] + cy])


def render_object(object_id: str, scale: int = 3) -> np.ndarray:
    """The cropped (H, W, 3) uint8 RGB view of one object."""

    info = find_object(object_id)
    scenario = Scenario(object=ObjectConfig(catalog_id=object_id, x=OBJECT_XY[0], y=OBJECT_XY[1],
                                           yaw=SHEET_YAW_RAD))
    front = modalities.get("rgb")
    camera = copy.deepcopy(scenario.cameras[front.sensor])
    camera.width, camera.height = camera.width * scale, camera.height * scale
    scenario.cameras[front.sensor] = camera
    station = build_station(scenario)
    context = station.diagram.CreateDefaultContext()
    image = np_image(station.diagram.GetOutputPort(front.station_port).Eval(context))
    u, v = _project(camera, [OBJECT_XY[0], OBJECT_XY[1], 0.5 * info.size_m[2]])
    w, h = TILE_PX
    x0 = int(np.clip(round(u - w / 2), 0, image.shape[1] - w))
    y0 = int(np.clip(round(v - h / 2), 0, image.shape[0] - h))
    return image[y0:y0 + h, x0:x0 + w]


def _caption(info) -> list:
    short = info.id.split("-")
    head = "-".join(short[:2])
    return [f"{head} {info.family}", f"{info.material} {1000 * info.mass_kg:.0f} g"
            + (" HELD-OUT" if info.split == "heldout" else "")]


def contact_sheet(infos, columns: int = 10, progress=None) -> np.ndarray:
    """(H, W, 3) uint8 RGB grid of labelled object views."""
    w, h = TILE_PX
    rows = -(-len(infos) // columns)
    sheet = np.full((rows * (h + CAPTION_PX), columns * w, 3), 255, dtype=np.uint8)
    for index, info in enumerate(infos):
        tile = render_object(info.id)
        r, c = divmod(index, columns)
        y, x = r * (h + CAPTION_PX), c * w
        sheet[y:y + h, x:x + w] = tile
        for line, text in enumerate(_caption(info)):
            cv2.putText(sheet, text, (x + 4, y + h + 13 + 15 * line), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        (160, 0, 0) if info.split == "heldout" else (0, 0, 0), 1, cv2.LINE_AA)
        if progress:
            progress(info)
    return sheet


def write_png(path, rgb: np.ndarray) -> None:
    storage.write_png(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
