"""The grasp-outcome networks of the paper's Table 1 (section 3 and 6.1).

One torchvision ResNet per camera, shared within it: both frames (Ta, Tb) of a colour or depth
camera go through that camera's network, both GelSight differences (Tb - Ta) through the one
tactile network. What a modality is (its kind) comes from the modality registry
(drake_grasp/modalities.py), so a variant may list any registered camera, e.g. a wrist camera.
Each network's spatially pooled penultimate features are concatenated (with the gripper pose's
three-layer MLP features for `vision_pose`) into a two-layer fully connected head whose single
output is the success logit.

Weights: from scratch by default (a deviation from the paper, which starts from ImageNet: this
project cannot download weights). `weights: imagenet` loads torchvision's cached file and
raises FileNotFoundError naming where it must be when it is absent; a path loads that file.
"""

from pathlib import Path

import torch
import torchvision
from torch import nn

from drake_grasp import modalities
from drake_grasp.adjustments import AdjustmentRange
from drake_grasp.variants import inputs_of
from training import pretrained
from training.config import BACKBONES  # noqa: F401  (the names, kept with the config that checks them)
from training.pretrained import WeightsError
from training.variants import VARIANTS  # noqa: F401  (Table 1's networks -> their inputs, read from here too)

IMAGENET_WEIGHTS = {
    "resnet18": torchvision.models.ResNet18_Weights.IMAGENET1K_V1,
    "resnet34": torchvision.models.ResNet34_Weights.IMAGENET1K_V1,
    "resnet50": torchvision.models.ResNet50_Weights.IMAGENET1K_V1,
}
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
DEPTH_MEAN_M, DEPTH_STD_M = 0.9, 0.3  # the table seen from the Kinect spans about 0.5-1.3 m
POSE_DIM = 7


def imagenet_weights_path(backbone: str):
    """Where the ImageNet weights of `backbone` are: the packaged file (training/pretrained.py)
    for EfficientNet-Lite0, torchvision's cache (hub dir / checkpoints / file) for the ResNets."""
    if backbone in pretrained.PACKAGED:
        return pretrained.packaged_path(backbone)
    url = IMAGENET_WEIGHTS[backbone].url
    return Path(torch.hub.get_dir()) / "checkpoints" / url.rsplit("/", 1)[-1]


def load_weights_file(weights: str, backbone: str) -> dict:
    """The state dict named by `weights` ('imagenet' or a path); never downloads. A packaged
    file is refused unless its SHA-256 is the pinned one (training/pretrained.py)."""
    if weights == "imagenet" and backbone in pretrained.PACKAGED:
        return pretrained.load_packaged(backbone)
    path = imagenet_weights_path(backbone) if weights == "imagenet" else Path(weights)
    if not path.is_file():
        where = f"torchvision's cache ({path})" if weights == "imagenet" else str(path)
        known = f"torchvision's {IMAGENET_WEIGHTS[backbone]}" if backbone in IMAGENET_WEIGHTS else "its weights"
        raise FileNotFoundError(
            f"ImageNet weights for {backbone} not found at {where}; nothing is downloaded at run time. "
            f"Copy the file there ({known}), give its path as model.weights, or train from scratch with "
            f"model.weights=none")
    return torch.load(path, map_location="cpu", weights_only=True)


LITE0_STRIDE16_BLOCKS, LITE0_STRIDE16_FEATURES = 11, 112  # blocks 0-10 end at stride 16, 112 channels


class LiteTrunk(nn.Module):
    """EfficientNet-Lite0 (efficientnet_lite_pytorch) without its classifier: (B, 3, S, S) ->
    its last feature map (B, 1280, ~S / 32, ~S / 32), or at stride 16 the output of its
    eleventh block (B, 112, ~S / 16, ~S / 16): at the cpu preset's 84 px the last map is 2 x 2,
    too coarse to say where the object sits in the window; the stride-16 map is 5 x 5."""

    def __init__(self, stride: int = 32):
        super().__init__()
        self.net = pretrained.lite0_architecture()
        self.net._fc = nn.Identity()  # the 1,000 ImageNet classes: not ours
        self.stride = stride
        if stride == 16:  # the later blocks and the head convolution are not used: not kept
            self.net._blocks = self.net._blocks[:LITE0_STRIDE16_BLOCKS]
            self.net._conv_head = self.net._bn1 = None

    def forward(self, x):
        if self.stride == 32:
            return self.net.extract_features(x)
        x = self.net._swish(self.net._bn0(self.net._conv_stem(x)))
        for block in self.net._blocks:
            x = block(x, drop_connect_rate=None)  # a frozen trunk: no stochastic depth
        return x


def backbone(name: str, weights: str = "none", stride: int = 32) -> tuple:
    """(trunk returning its feature map at `stride` (B, D, h, w), D): a torchvision ResNet without
    its pooling and classifier (stride 32, through layer4; 16, through layer3), or
    EfficientNet-Lite0 without its classifier (LiteTrunk)."""
    if name == "efficientnet_lite0":
        trunk = LiteTrunk(stride)
        if weights != "none":
            state = load_weights_file(weights, name)
            kept = trunk.net.state_dict()
            missing = trunk.net.load_state_dict({k: v for k, v in state.items() if k in kept}, strict=False)
            if missing.missing_keys:
                raise WeightsError(f"{weights}: no weights for {', '.join(missing.missing_keys[:3])}")
        return trunk, pretrained.LITE0_FEATURES if stride == 32 else LITE0_STRIDE16_FEATURES
    net = getattr(torchvision.models, name)(weights=None)
    if weights != "none":
        net.load_state_dict(load_weights_file(weights, name))
    layers = list(net.children())[:-2]  # through layer4
    if stride == 16:
        layers = layers[:-1]  # through layer3, half layer4's channels
    features = net.fc.in_features if stride == 32 else net.fc.in_features // 2
    return nn.Sequential(*layers), features


def first_convolution(trunk: nn.Module) -> nn.Conv2d:
    """The trunk's first convolution (to compare weights with the file they came from)."""
    return next(m for m in trunk.modules() if isinstance(m, nn.Conv2d))


def input_normalisation(name: str) -> tuple:
    """(mean, std) of the colour input the trunk's ImageNet weights were trained on: torchvision's
    for the ResNets; 127/255 and 128/255 for EfficientNet-Lite0, whose weights were converted from
    TensorFlow's ([-1, 1] inputs; docs/decisions.md, "ImageNet-initialised trunks (issue 28)")."""
    if name == "efficientnet_lite0":
        return (127 / 255,) * 3, (128 / 255,) * 3
    return IMAGENET_MEAN, IMAGENET_STD


class PoseNet(nn.Module):
    """The gripper pose (B, 7) through three fully connected layers -> (B, hidden)."""

    def __init__(self, hidden: int):
        super().__init__()
        self.layers = nn.Sequential(nn.Linear(POSE_DIM, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                    nn.Linear(hidden, hidden), nn.ReLU())

    def forward(self, pose):
        return self.layers(pose)


class AdjustmentNet(nn.Module):
    """A regrasp adjustment (B, 5) [dx, dy, dz, dphi, dF] in the gripper frame, scaled by the draw's
    half-widths (drake_grasp/adjustments.py AdjustmentRange: each entry in [-1, 1], so metres,
    radians and newtons weigh alike), through three fully connected layers -> (B, hidden), as
    the pose's (issue 32)."""

    def __init__(self, hidden: int):
        super().__init__()
        half = torch.tensor(AdjustmentRange().half_widths(), dtype=torch.float32)
        self.register_buffer("half_widths", half, persistent=False)
        self.layers = nn.Sequential(nn.Linear(len(half), hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                    nn.Linear(hidden, hidden), nn.ReLU())

    def forward(self, adjustment):
        return self.layers(adjustment / self.half_widths)


class MapReader(nn.Module):
    """A trunk's feature map (N, D, h, w) -> (N, width) features. spatial_grid 0: global average
    pooling, D features (the paper's ResNet). Otherwise a 1x1 convolution to `channels` and an
    average pool to a grid x grid map, flattened: where a feature is in the image survives, which
    global pooling discards (issue 28: the gripper's offset across the jaw is a position)."""

    def __init__(self, features: int, *, grid: int, channels: int):
        super().__init__()
        self.grid = grid
        if grid:
            self.reduce = nn.Sequential(nn.Conv2d(features, channels, 1), nn.ReLU(), nn.AdaptiveAvgPool2d(grid))
            self.width = channels * grid * grid
        else:
            self.width = features

    def forward(self, maps):
        if not self.grid:
            return maps.mean(dim=(2, 3))
        return self.reduce(maps).flatten(1)


class GraspNet(nn.Module):
    """Success logit (B,) from a batch dict of the inputs in VARIANTS[variant] (dataset.py).

    Two stages, so a frozen trunk's output can be cached (training/trunk_cache.py): `trunk_maps`
    runs the trunks ({modality: (B, frames, D, h, w)}), `from_maps` the trainable rest (the map
    readers, the pose network and the head). With model.freeze_trunk the trunks keep their
    weights and stay in evaluation mode (their BatchNorm statistics are ImageNet's)."""

    def __init__(self, variant: str, model_config, inputs=None):
        """`inputs`: the modalities to read instead of VARIANTS[variant] (the trunk cache builds one
        network over every image modality it caches)."""
        super().__init__()
        self.variant = variant
        self.modalities = tuple(inputs) if inputs is not None else inputs_of(variant)  # ValueError if unknown
        name, weights = model_config.backbone, model_config.weights
        self.frozen = model_config.freeze_trunk
        kinds = {m: modalities.get(m).kind for m in self.modalities}
        # Branches by kind, created in a fixed order (colour cameras, depth cameras, the shared
        # tactile trunk, the pose) so a variant's initial weights do not depend on how its
        # modalities are listed. Each camera has its own trunk over its Ta and Tb frames.
        self.cameras = [m for kind in ("color", "depth") for m in self.modalities if kinds[m] == kind]
        self.trunks, self.readers = nn.ModuleDict(), nn.ModuleDict()
        reader = dict(grid=model_config.spatial_grid, channels=model_config.spatial_channels)
        trunk = dict(weights=weights, stride=model_config.trunk_stride)
        width = 0
        for camera in self.cameras:
            self.trunks[camera], d = backbone(name, **trunk)
            self.readers[camera] = MapReader(d, **reader)
            width += 2 * self.readers[camera].width  # Ta and Tb
        # The GelSight pads share one trunk (one sensor design), each seen as Tb - Ta.
        self.sensors = [m for m in modalities.MODALITIES if m in kinds and kinds[m] == "tactile"]
        if self.sensors:
            self.tactile, d = backbone(name, **trunk)
            self.tactile_reader = MapReader(d, **reader)
            width += len(self.sensors) * self.tactile_reader.width
        self.poses = [m for m in self.modalities if kinds[m] == "pose"]
        if self.poses:
            self.pose_net = PoseNet(model_config.pose_hidden)
            width += model_config.pose_hidden
        self.adjustments = [m for m in self.modalities if kinds[m] == "adjustment"]
        if self.adjustments:
            self.adjustment_net = AdjustmentNet(model_config.pose_hidden)
            width += model_config.pose_hidden
        self.kinds = kinds
        self.head = nn.Sequential(nn.Linear(width, model_config.head_hidden), nn.ReLU(),
                                  nn.Linear(model_config.head_hidden, 1))
        mean, std = input_normalisation(name)
        self.register_buffer("rgb_mean", torch.tensor(mean).view(1, 1, 3, 1, 1), persistent=False)
        self.register_buffer("rgb_std", torch.tensor(std).view(1, 1, 3, 1, 1), persistent=False)
        if self.frozen:
            for trunk in self.frozen_trunks():
                trunk.requires_grad_(False)

    def frozen_trunks(self) -> list:
        return list(self.trunks.values()) + ([self.tactile] if self.sensors else [])

    def train(self, mode: bool = True):
        super().train(mode)
        if self.frozen:  # a frozen trunk keeps ImageNet's BatchNorm statistics
            for trunk in self.frozen_trunks():
                trunk.eval()
        return self

    def trunk_input(self, modality: str, batch: dict):
        """(B, frames, 3, S, S) floats of `modality` as its trunk reads them: a colour camera's [Ta,
        Tb] normalised as the trunk's ImageNet weights expect; a depth camera's in metres about
        the table's distance, tiled to 3 channels; a GelSight pad's Tb - Ta in the colour scale."""
        kind = self.kinds[modality]
        if kind == "color":
            return (batch[modality].float() / 255.0 - self.rgb_mean) / self.rgb_std  # (B, 2, 3, S, S)
        if kind == "depth":
            depth = (batch[modality].float() - DEPTH_MEAN_M) / DEPTH_STD_M  # (B, 2, 1, S, S)
            return depth.expand(-1, -1, 3, -1, -1)
        return (batch[modality].float() / 255.0 / self.rgb_std[0]).unsqueeze(1)  # (B, 1, 3, S, S): a difference

    @staticmethod
    def _maps(trunk, frames):
        """(B, n, 3, S, S) -> every frame through one shared trunk -> (B, n, D, h, w)."""
        maps = trunk(frames.flatten(0, 1))
        return maps.view(*frames.shape[:2], *maps.shape[1:])

    def trunk_maps(self, batch: dict) -> dict:
        """{modality: (B, frames, D, h, w)} for every image modality of the variant."""
        maps = {camera: self._maps(self.trunks[camera], self.trunk_input(camera, batch)) for camera in self.cameras}
        for sensor in self.sensors:
            maps[sensor] = self._maps(self.tactile, self.trunk_input(sensor, batch))
        return maps

    def image_features(self, maps: dict) -> list:
        """The map readers' features [(B, width), ...] of trunk_maps's output."""
        features = []
        for camera in self.cameras:
            features.append(self.readers[camera](maps[camera].flatten(0, 1)).view(maps[camera].shape[0], -1))
        if self.sensors:
            gels = torch.cat([maps[s] for s in self.sensors], dim=1)  # (B, n, D, h, w)
            features.append(self.tactile_reader(gels.flatten(0, 1)).view(gels.shape[0], -1))
        return features

    def fuse(self, image_features: list, batch: dict):
        """The success logit (B,) from the image features and the batch's vectors (pose, adjustment)."""
        features = list(image_features)
        for pose in self.poses:
            features.append(self.pose_net(batch[pose].float()))  # (B, pose_hidden)
        for adjustment in self.adjustments:
            features.append(self.adjustment_net(batch[adjustment].float()))  # (B, pose_hidden)
        return self.head(torch.cat(features, dim=1)).squeeze(1)  # (B,)

    def from_maps(self, maps: dict, batch: dict):
        """The success logit (B,) from trunk_maps's output (and the batch's pose and adjustment)."""
        return self.fuse(self.image_features(maps), batch)

    def forward(self, batch: dict):
        if self.frozen:
            with torch.no_grad():
                maps = self.trunk_maps(batch)
        else:
            maps = self.trunk_maps(batch)
        return self.from_maps(maps, batch)
