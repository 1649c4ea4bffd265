"""The regrasp policy in the loop (drake_grasp/selection/regrasp_policy.py, issue 32): the first
grasp is the random search's, each rejected closure is followed by the adjustment the classifier
advises (the best its action-conditioned model rates), at most K regrasps, then a lift."""


import numpy as np
import pytest

from drake_grasp.adjustments import AdjustmentRange, apply_adjustment
from drake_grasp.plans import Proposal
from drake_grasp.selection.proposers import theta_bounds
from drake_grasp.selection.regrasp_policy import PLAN_TRIES, RegraspPolicy, adjusted_grasp, regrasp_judge
from drake_grasp.selection.runner import Scheme
from drake_grasp.selection.selector import proposal_rng
from drake_grasp.selection.world import EvalTrialSpec, EvaluationWorld


class LeaningScorer:
    """A synthetic action-conditioned model: the grasp as it is rates `now`; an adjustment rates
    higher the further it moves the grasp along +y_G (across the jaws), and nothing else counts."""

    variant = "regrasp_tactile"
    modalities = ("gelsight_left", "adjustment")
    rates_adjustments = True

    def __init__(self, now: float):
        self.now, self.rated = now, 0

    def score(self, ta, tb, pose=None) -> float:
        assert set(tb) == {"gelsight_left"} and set(ta) == {"gelsight_left"}  # the images at Ta and Tb
        return self.now

    def adjustment_rater(self, ta, tb, pose):
        def rate(adjustments):
            self.rated += len(adjustments)
            return 0.5 + 0.4 * np.tanh(np.asarray(adjustments)[:, 1] / 0.005)

        return rate


def test_the_policy_closes_on_the_advised_adjustments_and_lifts_after_k_regrasps(rigid_fast_scenario):
    scenario = rigid_fast_scenario
    scorer = LeaningScorer(now=0.2)  # never reaches the threshold: every regrasp is used
    world = EvaluationWorld(scenario, scorer=scorer, threshold=0.9, regrasps=2, scheme_name="regrasp_tactile+regrasp")
    spec = EvalTrialSpec(scenario.object.catalog_id, trial=1, seed=4)
    outcome = world.run(spec)
    assert outcome.status == "lifted", outcome.failure
    assert outcome.attempts == 3  # the first grasp and K = 2 regrasps, the last lifted
    first, second, third = (np.asarray(t) for t in outcome.thetas)
    # The first grasp is the random search's first proposal of the same trial (paired with Table 2).
    fit = world.world.state().fit
    planner = world.world.machine.source.planner
    np.testing.assert_allclose(first, planner.draw_theta(fit, proposal_rng((4, spec.object_key, 1), 0)))
    for before, after, advice in zip((first, second), (second, third), outcome.advice[:2], strict=True):
        advised = np.asarray(advice[1:])
        assert advised[1] > 0.8 * AdjustmentRange().dy_m  # the search found the model's best direction
        np.testing.assert_allclose(after, adjusted_grasp(before, advised, fit))
    assert outcome.advice[2] is None  # the lifted closure asks no advice
    assert outcome.scores == [0.2, 0.2, 0.2] and scorer.rated > 0


def test_the_policy_lifts_the_first_grasp_it_rates_at_the_threshold(rigid_fast_scenario):
    scenario = rigid_fast_scenario
    world = EvaluationWorld(scenario, scorer=LeaningScorer(now=0.95), threshold=0.9, regrasps=3)
    outcome = world.run(EvalTrialSpec(scenario.object.catalog_id, trial=0, seed=4))
    assert outcome.attempts == 1 and outcome.status == "lifted" and outcome.advice == [None]
    assert "advice" not in outcome.to_dict()  # written as the paper's schemes' trials are


def test_the_policy_needs_an_action_conditioned_model(rigid_fast_scenario):
    scorer = LeaningScorer(now=0.5)
    plain = type("Plain", (), {"variant": "tactile", "modalities": ("gelsight_left",),
                               "score": lambda self, ta, tb, pose=None: 0.5})()
    with pytest.raises(ValueError, match="action-conditioned"):
        EvaluationWorld(rigid_fast_scenario, scorer=plain, regrasps=2)
    assert scorer.rates_adjustments


def test_an_adjusted_grasp_stays_in_the_random_searchs_grasp_space():
    fit = type("Fit", (), {"x": 0.55, "y": 0.0, "top_z": 0.06})()
    theta = np.array([0.55, 0.0, 0.03, 0.0, 30.0])
    small = adjusted_grasp(theta, [0.004, 0.0, 0.0, 0.1, 2.0], fit)
    np.testing.assert_allclose(small, apply_adjustment(theta, [0.004, 0.0, 0.0, 0.1, 2.0]))  # inside: unchanged
    low, high = theta_bounds(fit)
    far = adjusted_grasp(theta, [0.0, 0.0, -0.05, 0.0, 10.0], fit)  # 5 cm up and 40 N: both beyond the bounds
    assert far[2] == high[2] and far[4] == high[4] == 35.0
    assert np.all(far[[0, 1, 2, 4]] >= low[[0, 1, 2, 4]]) and 0.0 <= far[3] < np.pi


class _Planner:
    """Plans a grasp only within `reach_m` of y = 0: the policy's halvings and fallback."""

    def __init__(self, reach_m: float):
        self.reach_m = reach_m

    def plan_theta(self, theta, fit):
        if abs(theta[1]) > self.reach_m:
            raise RuntimeError("IK failed")
        return ("plan", tuple(theta))

    def draw_theta(self, fit, rng):
        return np.array([0.0, 0.0, 0.05, 0.0, 20.0])


def test_an_unplannable_advice_is_halved_then_replaced_by_the_random_proposal():
    advice = np.array([0.8, 0.0, 0.01, 0.0, 0.0, 0.0])  # +1 cm across the jaws: y_W -1 cm at phi = 0
    history = ((np.array([0.0, 0.0, 0.05, 0.0, 20.0]), 0.1),)
    fit = type("Fit", (), {"x": 0.0, "y": 0.0, "top_z": 0.08})()
    halved = RegraspPolicy(_Planner(reach_m=0.003)).next(fit, history, (0, 1, 2), 1, advice=advice)
    assert halved.plan is not None and halved.plan_failures == 2  # 1 cm, 5 mm failed; 2.5 mm planned
    np.testing.assert_allclose(halved.info.applied, advice[1:] / 4)
    assert not halved.info.fallback
    fallback = RegraspPolicy(_Planner(reach_m=0.0001)).next(fit, history, (0, 1, 2), 1, advice=advice)
    assert isinstance(fallback, Proposal) and fallback.info.fallback and fallback.plan is not None
    assert fallback.plan_failures == PLAN_TRIES
    np.testing.assert_allclose(fallback.theta, [0.0, 0.0, 0.05, 0.0, 20.0])  # the random search's draw


def test_a_regrasp_scheme_is_checked_and_the_selection_schemes_keep_their_identity():
    with pytest.raises(ValueError, match="baseline"):
        Scheme("baseline", policy="regrasp")
    with pytest.raises(ValueError, match="--policy"):
        Scheme("baseline", policy="dance")
    with pytest.raises(ValueError, match="--regrasps"):
        regrasp_judge(0.9, -1)
    judge = regrasp_judge(0.9, 3)
    assert judge.max_attempts == 4 and judge.lift_last and judge.reads_probability
    assert "policy" not in Scheme("baseline").identity()  # evaluations made before the policy are reused
