"""The regrasp trial's grasps (drake_grasp/collection/regrasp.py, issue 32): the first closure is
the plain collection draw of the same trial, observed and released by the scripted judge; the
second is that grasp adjusted in its gripper frame, and it is the one lifted."""

import dataclasses as dc

import numpy as np
import pytest

from drake_grasp.adjustments import AdjustmentRange, apply_adjustment
from drake_grasp.collection.planner import CylinderGraspPlanner
from drake_grasp.collection.regrasp import REGRASP_JUDGE, RegraspDraw
from drake_grasp.collection.trial import TrialSpec
from drake_grasp.controllers import Mode
from drake_grasp.plans import Judge
from drake_grasp.scenario import depth_camera
from drake_grasp.world import GraspWorld


def test_a_regrasp_trial_releases_the_collection_grasp_and_lifts_it_adjusted(rigid_fast_scenario):
    scenario = rigid_fast_scenario
    planner = CylinderGraspPlanner(depth_camera_config=depth_camera(scenario), lift_m=scenario.procedure.lift_m,
                                   hold_s=scenario.procedure.hold_s)
    world = GraspWorld(scenario, source=RegraspDraw(planner), judge=REGRASP_JUDGE)
    spec = TrialSpec(index=3, dataset_seed=5, object_id=scenario.object.catalog_id)
    world.reset(trial_words=(spec.dataset_seed, spec.index), placement=spec.placement(), gel_generation=(0, 0),
                snapshot=9)
    state = world.run_closures(20.0)
    assert state.mode == Mode.LIFT, state.failure
    first, second = state.attempts
    assert (first.accepted, second.accepted) == (False, True)
    assert first.score is None and second.score is None  # scripted: no classifier read
    # The first grasp is plain collection trial 3's draw (the datasets pair trial by trial).
    np.testing.assert_allclose(first.theta, planner.draw_theta(state.fit, np.random.default_rng([5, 3])))
    info = state.plan_info
    np.testing.assert_allclose(info.first_theta, first.theta)
    np.testing.assert_allclose(second.theta, apply_adjustment(first.theta, info.adjustment))
    assert np.any(info.adjustment != 0) and np.all(np.abs(info.adjustment) <= AdjustmentRange().half_widths())
    assert not state.observations  # no re-imaging between the two closures


def test_a_scripted_judge_reads_no_probability_and_lifts_a_closure_it_can_reach():
    assert not REGRASP_JUDGE.reads_probability and Judge().reads_probability
    with pytest.raises(ValueError, match=r"lifts a closure in \[0, 2\)"):
        Judge(max_attempts=2, lift_at=2)


def test_a_regrasp_collection_stores_the_adjustment_and_pairs_with_the_plain_one(tmp_path, fast_scenario_yaml,
                                                                                 rigid_fast_scenario):
    """Two regrasp trials round-trip through the dataset: the adjustment is a column, the first
    grasp is the plain collection's trial by trial, and a plain run cannot resume the folder."""
    from drake_grasp.collection.runner import CollectionPlan, collect
    from drake_grasp.dataset import Dataset

    object_id = rigid_fast_scenario.object.catalog_id
    plain = CollectionPlan(object_ids=(object_id,), trials=2, seed=7, shard_size=2, scenario_yaml=fast_scenario_yaml)
    regrasp = dc.replace(plain, regrasp=True)
    collect(tmp_path / "plain", plain, progress=False)
    collect(tmp_path / "regrasp", regrasp, progress=False)
    plain_data, regrasp_data = Dataset(tmp_path / "plain"), Dataset(tmp_path / "regrasp")
    valid = regrasp_data.column("valid").astype(bool)
    assert valid.any()
    adjustments = regrasp_data.column("regrasp_adjustment")
    assert adjustments.shape == (2, 5) and np.all(np.isfinite(adjustments[valid]))
    assert np.all(np.abs(adjustments[valid]) <= AdjustmentRange().half_widths())
    np.testing.assert_allclose(regrasp_data.column("theta")[valid], plain_data.column("theta")[valid])
    with pytest.raises(KeyError):
        plain_data.column("regrasp_adjustment")  # a single-grasp dataset has no such column
    with pytest.raises(ValueError, match="regrasp"):
        collect(tmp_path / "regrasp", dc.replace(plain, trials=3), progress=False)
