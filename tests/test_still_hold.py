"""Ending a still hold (drake_grasp/still_hold.py): what counts as still, and that it is the default."""

import numpy as np
import pytest
from pydrake.multibody.math import SpatialVelocity

from drake_grasp import still_hold
from drake_grasp.scenario import Scenario
from drake_grasp.station import build_station

SMALL_IMAGES = """
cameras:
  kinect_color: {width: 32, height: 18}
  kinect_depth: {width: 32, height: 26}
"""


@pytest.fixture(scope="module")
def station():
    from drake_grasp.scenario import load_scenario

    return build_station(load_scenario(data=SMALL_IMAGES))


def _context_at(station, t_s, *, object_speed_m_per_s=0.0, finger_speed_m_per_s=0.0):
    context = station.diagram.CreateDefaultContext()
    context.SetTime(t_s)
    plant, plant_context = station.plant, station.plant.GetMyMutableContextFromRoot(context)
    # The object's floating joint is to the world, so V_JpJc is its spatial velocity in the world.
    plant.SetFreeBodySpatialVelocity(context=plant_context, body=station.object_body, V_JpJc=SpatialVelocity(
        np.zeros(3), np.array([object_speed_m_per_s, 0.0, 0.0])))
    plant.SetVelocities(plant_context, station.wsg, np.array([-finger_speed_m_per_s, finger_speed_m_per_s]))
    return context


def test_the_hold_is_still_only_after_a_window_at_rest_and_the_minimum_hold(station):
    watch = still_hold.StillnessWatch(station, hold_start_s=1.0)
    window, t = still_hold.STILL_WINDOW_S, 1.0
    assert watch.at_rest(_context_at(station, t))
    assert not watch.still(_context_at(station, t))  # rest has only begun
    assert not watch.still(_context_at(station, t + 0.5 * window))
    assert watch.still(_context_at(station, t + max(window, still_hold.MIN_HOLD_S)))


def test_any_motion_restarts_the_window(station):
    watch = still_hold.StillnessWatch(station, hold_start_s=0.0)
    speed = 2 * still_hold.STILL_SPEED_M_PER_S
    assert not watch.still(_context_at(station, 0.0))
    assert not watch.still(_context_at(station, 0.25, object_speed_m_per_s=speed))  # the object creeps
    assert not watch.still(_context_at(station, 0.30))  # at rest again: a new window from 0.30 s
    assert not watch.still(_context_at(station, 0.30 + 0.5 * still_hold.STILL_WINDOW_S))
    assert watch.still(_context_at(station, 0.30 + still_hold.STILL_WINDOW_S))
    squeezing = still_hold.StillnessWatch(station, hold_start_s=0.0)
    finger_speed = 2 * still_hold.STILL_FINGER_SPEED_M_PER_S
    assert not squeezing.at_rest(_context_at(station, 1.0, finger_speed_m_per_s=finger_speed))


def test_the_defaults_end_a_still_hold_as_the_scenario_file_says():
    # Outcome-changing, on since the paired convergence study backs it (docs/decisions.md,
    # "Collection speed: the profile and ending a still hold early"); false holds the full 2 s.
    assert Scenario().procedure.end_still_hold is True
