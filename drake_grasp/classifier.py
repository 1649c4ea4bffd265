"""The grasp-outcome classifier as a Drake system: sensor images in, success probability out.

The system reads the modalities its model reads (front colour and depth images, both GelSight
images, the gripper pose), keeps the images of the reference moment Ta itself (when its
`take_reference` input is 1, as the grasp machine signals at the end of REST), and reports the
success probability of the grasp now closed on its output port. The probability is computed only
when the port is read (the grasp machine's judge reads it at Tb), so the cameras and GelSight
sensors render only then. Any diagram can reuse it: a regrasping controller would read the same
port.

The model is a *scorer*: any object with `modalities` (names from the modality registry),
`variant` (a label) and `score(ta, tb, pose) -> probability`, where `ta` and `tb` map each image
modality to its array ("rgb" (H, W, 3) uint8, "depth" (H, W) float32 m, "gelsight_left" /
"gelsight_right" (H, W, 3) uint8) and `pose` is the grasp frame at Tb, [x, y, z, qw, qx, qy, qz]
(None unless the model reads it). training.scorer.ModelScorer is the trained network's.

An action-conditioned scorer (a regrasp model, issue 32: it also has `adjustment_rater(ta, tb,
pose) -> rate(adjustments) -> probabilities`, the images' features computed once) gives the
probability of the grasp unchanged on `success_probability` and, on `regrasp_advice`, the
adjustment it rates best and that rating: a cross-entropy search over adjustments in the
gripper frame (drake_grasp/adjustments.py) with no change excluded, from a fixed stream, so the
advice is a function of the images alone. The grasp machine of a regrasp policy reads both at
Tb (selection/regrasp_policy.py).
"""

import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_grasp import modalities
from drake_grasp.adjustments import AdjustmentRange, SearchSettings, cross_entropy_search
from drake_grasp.controllers import UPDATE_PERIOD_S
from drake_grasp.plans import ADVICE_SIZE

ADVICE_SEED = 0x52656772  # "Regr": the advice's search stream, the same at every Tb

# The value an image input port of each kind carries (modalities.py).
PORT_VALUES = {"color": ImageRgba8U, "depth": ImageDepth32F, "tactile": lambda: np.zeros((1, 1, 3), np.uint8)}


class _Reference(dict):
    """The Ta images (modality -> array). Drake clones abstract state on every update; the arrays
    are never changed in place, so a shallow copy is a safe clone."""

    def __deepcopy__(self, memo):
        return _Reference(self)


class GraspOutcomeClassifier(LeafSystem):
    """A scorer wired to the station's sensors (module docstring).

    .. pydrake_system::

        name: GraspOutcomeClassifier
        input_ports:
        - take_reference
        - <modality>_image (one per image modality the model reads, e.g. rgb_image, gelsight_left_image)
        - body_poses (if the model reads the gripper pose or a front camera: the grasp window)
        output_ports:
        - success_probability
        - regrasp_advice (an action-conditioned scorer's)

    The input ports are named by the modality registry (drake_grasp/modalities.py,
    `Modality.input_port`), which also says which station port feeds each.
    """

    def __init__(self, *, scorer, grasp_frame=None, span: AdjustmentRange | None = None,
                 search: SearchSettings | None = None):
        """grasp_frame: the station plant's `grasp_center` frame (only for models reading the pose);
        span, search: the adjustments an action-conditioned scorer's advice searches over, and how."""
        super().__init__()
        self._scorer = scorer
        self._modalities = tuple(scorer.modalities)
        readable = [m.name for m in modalities.MODALITIES.values() if m.model_input]
        self._span, self._search = span or AdjustmentRange(), search or SearchSettings()
        unknown = [m for m in self._modalities if m not in readable]
        if unknown:
            raise ValueError(f"the classifier cannot read modalities {unknown} (known: {', '.join(readable)})")
        self.seconds = 0.0  # wall time inside the scorer (a diagnostic, outside the context)
        self._take_reference_port = self.DeclareVectorInputPort("take_reference", 1)
        self._image_ports, self._kinds = {}, {}
        for name in self._modalities:
            modality = modalities.get(name)
            self._kinds[name] = modality.kind
            if modality.kind in PORT_VALUES:
                self._image_ports[name] = self.DeclareAbstractInputPort(
                    modality.input_port, AbstractValue.Make(PORT_VALUES[modality.kind]()))
        self._poses_port = None
        # The pose is an input of pose models, and the centre of the front images' grasp window
        # (training/transforms.py crop_box): any model with a front camera needs it too.
        if {"pose", "color", "depth"} & set(self._kinds.values()):
            if grasp_frame is None:
                raise ValueError("a model that reads the gripper pose or a front camera needs grasp_frame=")
            self._grasp_body_index = grasp_frame.body().index()
            self._X_BG = grasp_frame.GetFixedPoseInBodyFrame()
            self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._reference_index = self.DeclareAbstractState(AbstractValue.Make(_Reference()))
        self.DeclareVectorOutputPort("success_probability", 1, self._calc_probability)
        if getattr(scorer, "rates_adjustments", False):
            self.DeclareVectorOutputPort("regrasp_advice", ADVICE_SIZE, self._calc_advice)
        self.DeclarePeriodicUnrestrictedUpdateEvent(UPDATE_PERIOD_S, 0.0, self._latch_reference)

    @property
    def modalities(self) -> tuple:
        return self._modalities

    @property
    def variant(self) -> str:
        return getattr(self._scorer, "variant", "model")

    def reference(self, context) -> dict:
        """The images kept at Ta (empty before)."""
        return context.get_abstract_state(self._reference_index).get_value()

    def _latch_reference(self, context, state):
        if self._take_reference_port.Eval(context)[0] > 0.5:
            state.get_mutable_abstract_state(self._reference_index).set_value(_Reference(self.read_images(context)))

    def read_images(self, context) -> dict:
        """Copies of the images the model reads (rendered only now: cameras render on demand)."""
        return {name: as_array(port.Eval(context), self._kinds[name]) for name, port in self._image_ports.items()}

    def _observation(self, context, port: str) -> tuple:
        """(Ta images, Tb images, pose at Tb or None) for the scorer."""
        ta = self.reference(context)
        if self._image_ports and not ta:
            raise RuntimeError(f"GraspOutcomeClassifier: {port} read before the reference (Ta) "
                               "images were taken; connect take_reference")
        pose = self._grasp_pose(context) if self._poses_port is not None else None
        return ta, self.read_images(context), pose

    def _calc_probability(self, context, output: BasicVector):
        ta, tb, pose = self._observation(context, "success_probability")
        start = time.perf_counter()
        probability = float(self._scorer.score(ta, tb, pose))
        self.seconds += time.perf_counter() - start
        output.SetAtIndex(0, probability)

    def _calc_advice(self, context, output: BasicVector):
        ta, tb, pose = self._observation(context, "regrasp_advice")
        start = time.perf_counter()
        adjustment, probability = cross_entropy_search(  # the images' features once, the head per batch
            self._scorer.adjustment_rater(ta, tb, pose), np.random.default_rng(ADVICE_SEED), self._span,
            self._search, keep_current=False)
        self.seconds += time.perf_counter() - start
        output.SetFromVector(np.r_[probability, adjustment])

    def _grasp_pose(self, context) -> np.ndarray:
        X_WG = self._poses_port.Eval(context)[self._grasp_body_index] @ self._X_BG
        q = X_WG.rotation().ToQuaternion()
        return np.r_[X_WG.translation(), q.w(), q.x(), q.y(), q.z()]


def as_array(value, kind: str) -> np.ndarray:
    """A station port's value of a modality of this kind as the array the dataset stores."""
    if kind == "color":
        return np.array(value.data[..., :3], copy=True)  # (H, W, 3) uint8
    if kind == "depth":
        return np.array(value.data[..., 0], copy=True)  # (H, W) float32 m
    return np.array(value, copy=True)  # GelSight (H, W, 3) uint8, pressure (H, W) float32 Pa
