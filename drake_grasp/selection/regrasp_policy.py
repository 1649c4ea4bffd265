"""The regrasp policy (issue 32; Calandra et al., "More Than a Feeling", RA-L 2018) as parts of the
grasp machine (controllers.GraspMachine), beside the paper's random search (selector.py).

The loop: the first closure is the random search's first proposal (the same draw, so the policy
and Table 2's schemes are paired trial by trial and agree until the first verdict). At each Tb the
classifier, holding an action-conditioned model (drake_grasp/variants.py REGRASP_NETWORKS), rates
the grasp as it is (`success_probability`) and searches the adjustments of it in the gripper frame
for the one it rates best (`regrasp_advice`: classifier.py). The judge
(`plans.Judge(threshold, max_attempts=K + 1, lift_last=True)`) lifts when the grasp as it is
reaches the threshold; otherwise the fingers reopen, the arm rises to the pre-grasp pose and
closes again on the advised adjustment, without re-imaging the scene (the object is where the
rejected closure left it, as in the regrasp trials the model learnt from:
collection/regrasp.py). After K regrasps the last closure is lifted whatever its rating.

An advised grasp is kept inside the random search's grasp space (proposers.theta_bounds: x and y
within three proposal spreads of the fitted centre, z from the lowest safe height to the fitted
top, the data-collection force range): K regrasps in one direction would otherwise carry the grasp
where no grasp the model learnt from ever was (a 5-35 N collection force plus four 10 N steps).

An advised grasp that cannot be planned (IK, a height below the table, a force outside the rig's)
is tried at half the adjustment, PLAN_TRIES times; then the random search's proposal k of the
trial stands in, so the trial goes on as Table 2's would.
"""

import dataclasses as dc

import numpy as np

from drake_grasp.adjustments import apply_adjustment
from drake_grasp.plans import Judge, Proposal
from drake_grasp.selection.proposers import RandomProposer, theta_bounds
from drake_grasp.selection.selector import ProposedGrasps

PLAN_TRIES = 4  # halvings of an unplannable advised adjustment before the random proposal stands in
DEFAULT_REGRASPS = 4  # K: Table 2's tactile + vision scheme needed 4 closures in its median trial (small study)


def adjusted_grasp(theta, adjustment, fit) -> np.ndarray:
    """theta changed by `adjustment` in its gripper frame, kept inside the random search's bounds
    around `fit` (module docstring); phi stays in [0, pi) as apply_adjustment leaves it."""
    low, high = theta_bounds(fit)
    adjusted = apply_adjustment(theta, adjustment)
    phi = adjusted[3]
    adjusted = np.clip(adjusted, low, high)
    adjusted[3] = phi
    return adjusted


def regrasp_judge(threshold: float, regrasps: int) -> Judge:
    """Lift at the threshold; at most `regrasps` regrasps, then lift the last closure."""
    if int(regrasps) != regrasps or regrasps < 0:
        raise ValueError(f"--regrasps must be a non-negative integer, got {regrasps}")
    return Judge(threshold=threshold, max_attempts=int(regrasps) + 1, lift_last=True)


@dc.dataclass(frozen=True)
class RegraspInfo:
    """What the policy reports with each regrasp."""

    advised: np.ndarray  # the adjustment the classifier advised [dx, dy, dz, dphi, dF]
    applied: np.ndarray  # the one closed on (advised, or a fraction of it; zeros: the fallback)
    rated: float  # the advised adjustment's predicted success
    fallback: bool  # no fraction of it could be planned: the random search's proposal instead


class RegraspPolicy:
    """A grasp source: the random search's first grasp, then the advised adjustments (module docstring)."""

    needs_depth = True
    seed_words = 3  # [seed, object key, trial], as ProposedGrasps: the first grasps pair
    reobserves = False
    reads_advice = True

    def __init__(self, planner):
        self.planner = planner
        self._random = ProposedGrasps(planner, RandomProposer(planner), reobserve=False)

    def observe(self, depth_image):
        return self.planner.fit(depth_image)

    def next(self, fit, history, trial_words, attempt: int, advice=None) -> Proposal:
        if attempt == 0 or advice is None:
            return self._random.next(fit, history, trial_words, attempt)
        theta = np.asarray(history[-1][0], float)
        advised = np.asarray(advice[1:], float)
        failure = ""
        for halving in range(PLAN_TRIES):
            applied = advised * 0.5 ** halving
            adjusted = adjusted_grasp(theta, applied, fit)
            try:
                plan = self.planner.plan_theta(adjusted, fit)
            except (RuntimeError, ValueError) as error:  # IK failure, a height below the table, ...
                failure = f"regrasp {attempt}, {0.5 ** halving:g} of the advice: {error}"
                continue
            info = RegraspInfo(advised=advised, applied=applied, rated=float(advice[0]), fallback=False)
            return Proposal(plan, theta=adjusted, info=info, plan_failures=halving, failure=failure)
        proposal = self._random.next(fit, history, trial_words, attempt)
        info = RegraspInfo(advised=advised, applied=np.zeros(5), rated=float(advice[0]), fallback=True)
        return dc.replace(proposal, info=info, plan_failures=proposal.plan_failures + PLAN_TRIES,
                          failure=proposal.failure or failure)
