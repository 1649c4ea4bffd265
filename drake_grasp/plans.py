"""What the grasp machine (controllers.GraspMachine) is given: plans, proposals, sources, a judge.

A *source* tells the machine where its grasps come from. It has `needs_depth` (whether it looks
at the front depth image at Ta), `seed_words` (the length of the machine's trial parameter it
draws its random streams from), optionally `initial_plan` (a plan known before Ta), and
    observe(depth_image) -> observation   (ValueError: nothing to grasp; the trial fails)
    next(observation, history, trial_words, attempt) -> Proposal
where `history` is ((theta, score), ...) of the closures so far. `FixedGrasp` (the scripted
grasp) is here; `collection.planner.CollectionDraw` and `selection.selector.ProposedGrasps` are
the data-collection and selection sources.

A `Judge` lifts a closed grasp only when the classifier's success probability reaches its
threshold, and gives up after its cap on closures.
"""

import dataclasses as dc

import numpy as np

from drake_grasp.motion import REST_POSITIONS, WSG_OPEN_GAP_M
from drake_grasp.scenario import check_force

DEFAULT_THRESHOLD = 0.9  # the paper's: lift when the model predicts at least this
DEFAULT_MAX_ATTEMPTS = 50  # the paper's longest trial needed 45 grasps
# How a model scheme turns the network's logit into the probability it thresholds: "calibrated",
# sigmoid(logit / T) with the checkpoint's temperature (training/calibration.py); "raw", the plain
# sigmoid(logit), as the paper thresholds it (issue 28: Table 2 under both rules).
PROBABILITY_RULES = ("calibrated", "raw")
# How an evaluation chooses its grasps: "select", the paper's selection (a proposer, judged at the
# threshold, up to a cap); "regrasp", the regrasp policy (selection/regrasp_policy.py; issue 32).
POLICIES = ("select", "regrasp")
# A regrasp policy's advice at a rejected Tb (classifier.py regrasp_advice): [the rating of the
# best adjustment, dx, dy, dz, dphi, dF] in the gripper frame (drake_grasp/adjustments.py).
ADVICE_SIZE = 6


@dc.dataclass(frozen=True)
class GraspPlan:
    """Joint-space waypoints and gripper settings for one grasp."""

    q_pregrasp: np.ndarray
    q_grasp: np.ndarray
    q_lift: np.ndarray
    force_n: float
    open_gap_m: float = WSG_OPEN_GAP_M
    hold_s: float = 2.0
    q_rest: np.ndarray = dc.field(default_factory=lambda: REST_POSITIONS.copy())
    speed_fraction: float = 0.9

    def __post_init__(self):
        check_force("grasp force", self.force_n)
        if not 0 < self.open_gap_m <= 0.11:
            raise ValueError(f"open gap must be in (0, 0.11] m, got {self.open_gap_m}")
        if self.hold_s < 0:
            raise ValueError(f"hold time must be non-negative, got {self.hold_s} s")


@dc.dataclass(frozen=True)
class Proposal:
    """What a source gives for the next closure: a plan, or (plan None) why there is none."""

    plan: GraspPlan | None
    theta: np.ndarray | None = None  # [x, y, z, phi, F], when the source works in those terms
    info: object = None  # whatever the source reports (the data-collection draw: PlanInfo)
    plan_failures: int = 0  # draws dropped because they could not be planned (IK)
    failure: str = ""


class FixedGrasp:
    """A source with one fixed plan, known from the start (the scripted grasp)."""

    needs_depth = False
    seed_words = 0

    def __init__(self, plan: GraspPlan):
        self.initial_plan = plan

    def observe(self, depth_image):
        return None

    def next(self, observation, history, trial_words, attempt: int) -> Proposal:
        return Proposal(self.initial_plan)


@dc.dataclass(frozen=True)
class Judge:
    """Lift a closed grasp only if the success probability is at least `threshold`; give up
    after `max_attempts` rejected closures (both defaults of context parameters).

    `lift_last`: lift the last allowed closure instead of giving up (a regrasp policy's).
    `lift_at`: a scripted verdict instead: release every closure before closure `lift_at`
    (0-based) and lift that one, reading no probability (a regrasp trial of the collection
    observes its first closure and lifts the adjusted one: collection/regrasp.py)."""

    threshold: float = DEFAULT_THRESHOLD
    max_attempts: int = DEFAULT_MAX_ATTEMPTS
    lift_at: int | None = None
    # A regrasp policy's rule (issue 32): the last of the max_attempts closures is lifted whatever
    # its probability ("at most max_attempts - 1 regrasps, then lift"), not given up.
    lift_last: bool = False

    def __post_init__(self):
        check_selection(self.threshold, self.max_attempts)
        if self.lift_at is not None and not 0 <= self.lift_at < self.max_attempts:
            raise ValueError(f"a scripted judge lifts a closure in [0, {self.max_attempts}), got {self.lift_at}")

    @property
    def reads_probability(self) -> bool:
        """Whether the verdict reads the classifier's success probability (not scripted)."""
        return self.lift_at is None


def check_selection(threshold: float, max_attempts: int) -> None:
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"--threshold must be in [0, 1], got {threshold}")
    if int(max_attempts) != max_attempts or max_attempts < 1:
        raise ValueError(f"--max-attempts must be a positive integer, got {max_attempts}")
