"""The slip indicator of the lift and the hold (drake_grasp/slip.py): what counts as slip, when a
fall is, and that only motion along the pads' faces is slip."""

import numpy as np
import pytest
from pydrake.multibody.math import SpatialVelocity

from drake_grasp import slip
from drake_grasp.station import build_station

SMALL_IMAGES = """
cameras:
  kinect_color: {width: 32, height: 18}
  kinect_depth: {width: 32, height: 26}
"""


def test_onset_needs_the_speed_sustained_and_a_fall_needs_the_success_margin():
    fast = 2 * slip.SLIP_SPEED_M_PER_S
    speed = np.zeros(50)
    speed[5] = fast  # one sample: a blip, not slip
    speed[20:23] = fast  # sustained over SLIP_SUSTAIN_S: slip from 0.20 s
    assert np.isclose(slip.slip_onset_s(speed), 20 * slip.SAMPLE_S)
    assert np.isnan(slip.slip_onset_s(np.where(np.arange(50) % 2 == 0, fast, 0.0)))  # never two in a row
    lag = np.full(50, np.nan)
    lag[:40] = np.linspace(0.0, 0.01, 40)
    # A 20 mm lift fails the rule below 80%: the object falls once it lags by more than 4 mm.
    assert np.isclose(slip.fall_s(lag, 0.02, 0.8), np.flatnonzero(lag > 0.004)[0] * slip.SAMPLE_S)
    assert np.isnan(slip.fall_s(np.full(50, 0.003), 0.02, 0.8))


@pytest.fixture(scope="module")
def station():
    from drake_grasp.scenario import load_scenario

    return build_station(load_scenario(data=SMALL_IMAGES))


def test_only_motion_along_the_pads_faces_is_slip(station):
    context = station.diagram.CreateDefaultContext()
    plant, plant_context = station.plant, station.plant.GetMyMutableContextFromRoot(context)
    watch = slip.SlipWatch(station, plant.GetFrameByName("grasp_center"), 0.0, context)
    normal = plant.GetFrameByName("left_gel_face", station.wsg).CalcPoseInWorld(plant_context).rotation().matrix()[:, 2]
    along = np.cross(normal, [0.0, 0.0, 1.0] if abs(normal[2]) < 0.9 else [1.0, 0.0, 0.0])
    along /= np.linalg.norm(along)

    def speed_for(v, w=(0.0, 0.0, 0.0)):
        plant.SetFreeBodySpatialVelocity(context=plant_context, body=station.object_body,
                                         V_JpJc=SpatialVelocity(np.asarray(w, float), np.asarray(v, float)))
        return watch.slip_speed(plant_context)

    assert speed_for(np.zeros(3)) == 0.0  # everything at rest
    assert np.isclose(speed_for(0.01 * normal), 0.0, atol=1e-12)  # a squeeze, not slip
    assert np.isclose(speed_for(0.01 * along), 0.01)
    # Spinning about its own origin, the object moves at the pads by omega x r: slip there too.
    assert speed_for(np.zeros(3), w=[0.0, 0.0, 1.0]) > 0.0
