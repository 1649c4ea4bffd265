"""The regrasp trial's grasps (issue 32; docs/decisions.md, "Regrasp adjustments in the gripper
frame (issue 32)"): a grasp, then the same grasp adjusted, on one placement of the object.

`RegraspDraw` is a grasp source for the grasp machine (plans.py). Closure 0 is the data-collection
draw of the same trial words (collection.planner.CollectionDraw), so the first grasp of regrasp
trial i is the grasp of plain collection trial i with the same seed: the two datasets pair trial
by trial. Closure 1 is that grasp changed by an adjustment drawn from the trial's own regrasp
stream ([dataset seed, trial index, REGRASP_STREAM, retry]) within an `AdjustmentRange`
(drake_grasp/adjustments.py), redrawn when it cannot be planned (IK, a height below the table, a
force outside the rig's), at most PLAN_TRIES times. With the scripted judge
`plans.Judge(max_attempts=2, lift_at=1)` the machine observes the first closure (Tb), releases
it, retreats to its pre-grasp pose without re-imaging (`reobserves` is False: the object is where
the first closure left it), closes on the adjusted grasp and lifts that one: the label is the
adjusted grasp's.
"""

import dataclasses as dc

import numpy as np

from drake_grasp.adjustments import AdjustmentRange, apply_adjustment, draw_adjustment
from drake_grasp.collection.perception import CylinderFit
from drake_grasp.collection.planner import CollectionDraw, CylinderGraspPlanner
from drake_grasp.plans import Judge, Proposal

REGRASP_STREAM = 3  # the adjustments' stream id in [seed, trial, stream, retry]
PLAN_TRIES = 5  # adjustments drawn before the trial fails for want of a plannable one
REGRASP_JUDGE = Judge(threshold=0.0, max_attempts=2, lift_at=1)  # observe closure 0, lift closure 1


@dc.dataclass(frozen=True)
class RegraspInfo:
    """What the source reports with the adjusted grasp."""

    theta: np.ndarray  # the adjusted grasp [x, y, z, phi, F]
    fit: CylinderFit
    first_theta: np.ndarray  # the grasp it adjusts (closure 0's)
    adjustment: np.ndarray  # [dx, dy, dz, dphi, dF] in closure 0's gripper frame


class RegraspDraw:
    """A grasp source: the data-collection draw, then that grasp adjusted (module docstring)."""

    needs_depth = True
    seed_words = 2  # [dataset seed, trial index], as CollectionDraw
    reobserves = False

    def __init__(self, planner: CylinderGraspPlanner, span: AdjustmentRange | None = None):
        self.planner, self.span = planner, span or AdjustmentRange()
        self._first = CollectionDraw(planner)

    def observe(self, depth_image) -> CylinderFit:
        return self.planner.fit(depth_image)

    def next(self, fit: CylinderFit, history, trial_words, attempt: int) -> Proposal:
        if attempt == 0:
            return self._first.next(fit, history, trial_words, attempt)
        first_theta = np.asarray(history[0][0], float)
        failure = ""
        for retry in range(PLAN_TRIES):
            adjustment = draw_adjustment(np.random.default_rng([*trial_words, REGRASP_STREAM, retry]), self.span)
            theta = apply_adjustment(first_theta, adjustment)
            try:
                plan = self.planner.plan_theta(theta, fit)
            except (RuntimeError, ValueError) as error:  # IK failure, a height below the table, ...
                failure = f"adjustment {retry}: {error}"
                continue
            info = RegraspInfo(theta=theta, fit=fit, first_theta=first_theta, adjustment=adjustment)
            return Proposal(plan, theta=theta, info=info, plan_failures=retry, failure=failure)
        return Proposal(None, plan_failures=PLAN_TRIES,
                        failure=f"no plannable adjustment in {PLAN_TRIES} draws; last: {failure}")
