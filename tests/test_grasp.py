"""Scripted grasps decided by the simulated physics alone."""

import json

import pytest

from drake_grasp import cli, still_hold
from drake_grasp.grasp import GraspTarget, run_scripted_grasp
from drake_grasp.scenario import load_scenario


def _box_scenario(mass, friction, *, end_still_hold=True):
    return load_scenario(data=f"object: {{shape: box, size: [0.05, 0.05, 0.10], mass_kg: {mass}, "
                              f"friction: {friction}}}\nprocedure: {{end_still_hold: {str(end_still_hold).lower()}}}")


GRIP_AT_20_N = GraspTarget(x=0.55, y=0.0, z=0.05, yaw=0.0, force_n=20.0)


@pytest.fixture(scope="module")
def light_grippy_box():
    return run_scripted_grasp(GRIP_AT_20_N, _box_scenario(0.2, 0.8))


def _hold_s(result):
    """From the hold's start to Tc: the machine's DONE, or where an early end stopped the simulation."""
    return result.mode_times_s.get("DONE", result.sim_seconds) - result.mode_times_s["HOLD"]


def test_light_grippy_box_at_20_newtons_lifts_and_stays(light_grippy_box):
    result = light_grippy_box
    assert result.lifted
    assert result.lift_height_m == pytest.approx(0.10, abs=0.01)
    assert result.both_pads_in_contact
    assert result.grip_width_m == pytest.approx(0.05, abs=0.003)  # the box, less a little gel


def test_a_still_hold_ends_early_with_the_full_holds_outcome(light_grippy_box):
    # procedure.end_still_hold, on by default: the box held still ends the hold well before 2 s,
    # and the full 2 s hold of the same grasp gives the same outcome (docs/decisions.md,
    # "Collection speed: the profile and ending a still hold early").
    full = run_scripted_grasp(GRIP_AT_20_N, _box_scenario(0.2, 0.8, end_still_hold=False))
    assert _hold_s(full) >= 2.0
    assert max(still_hold.MIN_HOLD_S, still_hold.STILL_WINDOW_S) <= _hold_s(light_grippy_box) < 1.0
    assert light_grippy_box.lifted and full.lifted
    assert light_grippy_box.lift_height_m == pytest.approx(full.lift_height_m, abs=1e-3)


def test_each_gel_presses_with_half_the_grip_force(light_grippy_box):
    # The WSG's grip force is the two-jaw total (docs/hardware.md); each jaw carries half.
    for side in ("left", "right"):
        assert light_grippy_box.pad_forces_n[side] == pytest.approx(10.0, rel=0.1)


def test_heavy_slippery_box_at_5_newtons_does_not_lift():
    result = run_scripted_grasp(GraspTarget(x=0.55, y=0.0, z=0.05, yaw=0.0, force_n=5.0), _box_scenario(1.5, 0.2))
    assert not result.lifted
    assert result.lift_height_m < 0.02
    assert not result.both_pads_in_contact
    assert result.grip_width_m < 0.01  # the box slipped out and the fingers closed


def test_grasp_command_prints_one_json_object(capsys):
    status = cli.main(["grasp", "--shape", "cylinder", "--size", "0.03,0.10", "--mass", "0.3",
                       "--force", "15", "--json"])
    assert status == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("lifted", "lift_height_m", "both_pads_in_contact", "grip_width_m", "sim_seconds", "wall_seconds"):
        assert key in report
    assert report["lifted"] is True
    assert report["grip_width_m"] == pytest.approx(0.06, abs=0.004)


@pytest.mark.parametrize("argv, match", [
    (["grasp", "--force", "-3"], "outside the WSG-50"),
    (["grasp", "--force", "120"], "outside the WSG-50"),
    (["grasp", "--size", "a,b"], "--size"),
    (["grasp", "--mass", "0"], "object.mass_kg"),
])
def test_grasp_command_rejects_bad_input(argv, match, capsys):
    assert cli.main(argv) == 2
    assert match in capsys.readouterr().err
