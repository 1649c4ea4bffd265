"""Training configuration: dataclasses, the `cpu` and `gpu` presets, YAML files, overrides.

Layering follows the rest of the project: a preset -> a YAML file -> `--set key=value` overrides.
A YAML file may name the preset it starts from (`preset: cpu`, default `gpu`) and then give any
subset of the fields below, nested as in `Config.to_dict()`; unknown keys are rejected, naming
the key (training/config_merge.py merges the values and coerces them to each field's type).

Presets and their deviations from the paper (Calandra et al. 2017, section 3), which fine-tunes
ImageNet-initialised ResNet-50s at 256 / 224 px for 20 epochs with Adam at 1e-4 decayed tenfold
halfway. No ResNet-50 ImageNet file can be had here (nothing is downloaded; docs/decisions.md,
"ImageNet-initialised trunks (issue 28)"), so every image branch of both presets starts instead
from the one ImageNet-trained backbone a registry package ships, EfficientNet-Lite0
(training/pretrained.py, its SHA-256 pinned):

- `gpu` is the paper's procedure with that trunk: EfficientNet-Lite0 from ImageNet, fine-tuned,
  RGB and GelSight resized to 256 x 256 with random 224 x 224 crops, 20 epochs, Adam 1e-4
  decayed tenfold halfway. training/configs/paper.yaml is the paper's ResNet-50, for a machine
  that has torchvision's ImageNet file in its cache.
- `cpu` is sized for a 2-core CPU, where fine-tuning a trunk for thousands of steps does not
  fit: the ImageNet trunks are frozen (their outputs computed once per trial,
  training/trunk_cache.py) and what trains is the rest, a 1x1 convolution of each trunk's
  stride-16 feature map (5 x 5 at 84 px) kept on its 5 x 5 grid (so positions survive) and the
  fusion head, for 600 optimiser steps with model selection every 10 on held-out training
  objects (training/frozen.py; the budget, the readers and the augmentation measured in
  docs/decisions.md, "Training that converges (issue 28)").
  GelSight images are resized to 56 and cropped to 48 (the paper's 256/224 ratio); the front
  RGB and depth images are cropped to a 0.25 m window about the grasp (`data.crop_about: grasp`)
  and resized to 96 / 84, the smallest size at which a 7 cm object spans 20 px and a 1 cm gripper
  offset 2 px (issue 14; studies/input_size_sweep.py and docs/decisions.md, "Front cameras that
  see the grasp, and their input size (issue 14)", measure accuracy and time per size). The
  heads train on the centre window, as evaluation sees it (train.views 1; shifts and flips
  measured there changed no camera row detectably but depth's, one way).
  The earlier cpu recipe, ResNet-18 from scratch for 10 epochs (about 60 steps per run), is
  kept as training/configs/scratch.yaml for comparison.
- A trained trunk's BatchNorm statistics are re-estimated after training
  (train.bn_recalibration_batches, train.py says why); set it to 0 for the paper's plain
  procedure. A frozen trunk keeps ImageNet's.
- Both presets calibrate the success probability by temperature scaling (a deviation: the paper
  thresholds the raw sigmoid): a fifth of the training objects is held out of the fit to fit the
  temperature on (train.calibration, train.calibration_fraction; training/calibration.py). Set
  train.calibration=none for the paper's procedure, every training object in the fit.
"""

import dataclasses as dc
import math
import typing
from pathlib import Path

from drake_grasp import camera_view, rig
from training.calibration import METHODS as CALIBRATION_METHODS
from training.config_merge import merge, parse_override, read_yaml

CONFIG_DIR = Path(__file__).parent / "configs"  # named files: `tiny` (tests), `paper` (ImageNet start)
CROSS_VALIDATION = ("kfold", "random")  # evaluate.cross_validation
BACKBONES = ("resnet18", "resnet34", "resnet50", "efficientnet_lite0")  # model.backbone
MAX_IMAGE_PX = 4096  # the largest resize: a typo beyond it would ask for gigabytes per batch


@dc.dataclass
class CameraGeometry:
    """A pinhole camera in the world frame; image +x right, +y down, +z the optical axis."""

    # Defaults: the rig's colour camera (drake_grasp/rig.py, which the simulation's cameras use).
    position_m: list = dc.field(default_factory=lambda: list(rig.KINECT_COLOR_POSITION_M))
    rpy_deg: list = dc.field(default_factory=lambda: list(rig.KINECT_RPY_DEG))
    fov_deg: list = dc.field(default_factory=lambda: list(rig.KINECT_COLOR_FOV_DEG))  # horizontal, vertical


@dc.dataclass
class ImageSize:
    resize: int = 256  # pixels: the (cropped) image is resized to resize x resize ...
    crop: int = 224  # ... then a crop x crop window is taken (random in training, centred in eval)
    # Training's random window moves at most this many pixels from the centre each way (-1: over
    # the whole resize - crop margin, the paper's random crop); 0 keeps the centre window.
    max_shift: int = -1
    flip: bool = True  # training mirrors the window left-right half the time


@dc.dataclass
class DataConfig:
    rgb: ImageSize = dc.field(default_factory=ImageSize)
    gelsight: ImageSize = dc.field(default_factory=ImageSize)
    depth: ImageSize = dc.field(default_factory=ImageSize)
    # [top, left, bottom, right] pixels of the front images to keep; null: computed from the
    # camera geometry as the bounding box of the world box crop_x_m x crop_y_m x crop_z_m
    # (drake_grasp/camera_view.py crop_box).
    rgb_crop_box: typing.Optional[list] = None
    depth_crop_box: typing.Optional[list] = None
    rgb_camera: CameraGeometry = dc.field(default_factory=CameraGeometry)
    depth_camera: CameraGeometry = dc.field(default_factory=lambda: CameraGeometry(
        position_m=list(rig.KINECT_DEPTH_POSITION_M), fov_deg=list(rig.KINECT_DEPTH_FOV_DEG)))
    # The world box the front images are cropped to, [low, high] metres per axis. Default: where
    # objects and the gripper can be at Ta and Tb (camera_view.workspace_box_m, docs/hardware.md).
    crop_x_m: list = dc.field(default_factory=lambda: list(camera_view.workspace_box_m()[0]))
    crop_y_m: list = dc.field(default_factory=lambda: list(camera_view.workspace_box_m()[1]))
    crop_z_m: list = dc.field(default_factory=lambda: list(camera_view.workspace_box_m()[2]))
    # What the front images are cropped about: "grasp", a cube of grasp_window_m centred on the
    # grasp frame at Tb (the gripper's own pose, which the robot knows, and which the Tb image
    # shows anyway), the same box for Ta and Tb; or "workspace", the fixed world box above. The
    # grasp window shows the object and the fingers at a scale the workspace box, 0.43 m across,
    # only reaches with 2.3 times the pixels (docs/hardware.md, "Front cameras").
    crop_about: str = "grasp"
    grasp_window_m: float = 0.25
    num_workers: int = 2  # DataLoader worker processes (0: load in the training process)
    # Write the cropped + resized frames once to memory-mapped files (training/cache.py) instead of
    # decoding and resizing the full images every epoch. Worth it on few cores and small sizes.
    resize_cache: bool = False


@dc.dataclass
class ModelConfig:
    backbone: str = "resnet50"  # one of BACKBONES: resnet18 | resnet34 | resnet50 (torchvision) | efficientnet_lite0
    # none (from scratch) | imagenet (efficientnet_lite0: the packaged, SHA-256-pinned file,
    # training/pretrained.py; a ResNet: torchvision's cache) | path to a .pth
    weights: str = "none"
    # Keep the trunks' weights (and their BatchNorm statistics) and train the rest only: the
    # trunks' outputs are then computed once per trial and cached (training/trunk_cache.py).
    freeze_trunk: bool = False
    # How a trunk's last feature map becomes features: 0, global average pooling (the paper's
    # ResNet); g > 0, a 1x1 convolution to spatial_channels and a g x g average pool, flattened,
    # so where things are in the image survives (models.py MapReader; issue 28).
    spatial_grid: int = 0
    spatial_channels: int = 32
    # Where the trunk is read: 32, its last feature map (the paper's ResNet); 16, the map one
    # stage earlier (twice the resolution, fewer channels; models.py LiteTrunk, backbone).
    trunk_stride: int = 32
    head_hidden: int = 512  # the two-layer fusion head's hidden width
    pose_hidden: int = 64  # the three-layer gripper-pose network's width


@dc.dataclass
class TrainConfig:
    epochs: int = 20
    batch_size: int = 32
    lr: float = 1e-4  # Adam
    lr_decay_at: float = 0.5  # fraction of training after which the rate drops ...
    lr_decay_factor: float = 0.1  # ... by this factor
    seed: int = 0  # model initialisation and augmentation; split k trains with seed + k
    device: str = "auto"  # auto (cuda when present) | cpu | cuda
    amp: bool = True  # bfloat16 autocast on CUDA; ignored on CPU
    # Torch intra-op threads in the training process. The count fixes the order of float
    # reductions, so results are bit-identical only for one count: it is part of the config and
    # recorded in metrics.json (0: torch's default, the machine's core count, which is not).
    threads: int = 0
    eval_every_epoch: bool = False  # test accuracy after every epoch (costs an evaluation each)
    # A budget in optimiser steps (issue 28; model.freeze_trunk only, training/frozen.py): 0 trains
    # `epochs` epochs; n > 0 exactly n steps of batch_size trials, the rate decaying at lr_decay_at.
    steps: int = 0
    # Every select_every steps the loss and accuracy on the training objects held out for the
    # temperature are recorded (metrics.json "history", TensorBoard), and the weights with the
    # lowest held-out loss are the ones kept: model selection on objects the fit never saw. 0, or
    # train.calibration none (no objects held out): the last weights.
    select_every: int = 0
    # Views per trial of a frozen trunk's cache (training/trunk_cache.py): 1, the centre window
    # only (no augmentation); v > 1 adds v - 1 augmented windows, one drawn per item and step.
    views: int = 1
    # After training, re-estimate BatchNorm statistics over this many training batches with the
    # final weights (0: off, as the paper); see train.py.
    bn_recalibration_batches: int = 100
    # Calibrated probabilities (training/calibration.py; docs/decisions.md "Calibrated
    # probabilities (issue 15)"). "temperature": hold calibration_fraction of the training objects
    # (an object-wise split of them, training/splits.py, seeded with the run's seed) out of the
    # fit, then fit one temperature T to the trained network's logits on them (Guo et al. 2017);
    # the checkpoint keeps T and every probability is sigmoid(logit / T). "none": fit on every
    # training trial, T = 1 (the paper's plain sigmoid).
    calibration: str = "temperature"
    # 0.2: the ratio of the outer train/test split (evaluate.test_fraction, the paper's 80/20);
    # at the small scale 17 of 85 training objects (about 50 grasps), at the paper's about 1,750.
    calibration_fraction: float = 0.2


@dc.dataclass
class EvalConfig:
    # How Table 1 tests (issue 28): "kfold", object-wise k-fold cross-validation with k = splits,
    # every training object tested exactly once, so every row predicts the same test trials and
    # rows compare trial by trial (drake_grasp/stats.py); or "random", the paper's `splits`
    # random object-wise splits each holding out test_fraction of the objects (the paper: three).
    cross_validation: str = "kfold"
    splits: int = 5
    test_fraction: float = 0.2  # fraction of the objects held out for testing (random splits only)
    seed: int = 0  # the splits' seed
    svm_c: float = 1.0  # the indentation baseline's linear-SVM regularisation
    # Table 1 training runs at a time, in separate processes sharing the cores. On 2 CPU cores two
    # one-thread runs beat one two-thread run, and do not stall when another process takes a core.
    jobs: int = 1
    # Table 1 reports how often a test grasp's probability reaches this, and how often those
    # grasps succeed: the closed loop's lift threshold (drake_grasp/plans.py DEFAULT_THRESHOLD,
    # the paper's 0.9; tests/test_calibration.py checks they agree).
    lift_threshold: float = 0.9


@dc.dataclass
class Config:
    name: str = "gpu"
    data: DataConfig = dc.field(default_factory=DataConfig)
    model: ModelConfig = dc.field(default_factory=ModelConfig)
    train: TrainConfig = dc.field(default_factory=TrainConfig)
    evaluate: EvalConfig = dc.field(default_factory=EvalConfig)

    def to_dict(self) -> dict:
        return dc.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> "Config":
        return merge(cls(), values, "")


def gpu_preset() -> Config:
    return Config(name="gpu", data=DataConfig(num_workers=8),
                  model=ModelConfig(backbone="efficientnet_lite0", weights="imagenet"),
                  train=TrainConfig(batch_size=32))


FRONT_RESIZE_CPU, FRONT_CROP_CPU = 96, 84  # the paper's 256 / 224 ratio
# The cpu preset's heads on frozen trunks: measured, docs/decisions.md "Training that converges (issue 28)".
CPU_STEPS, CPU_SELECT_EVERY, CPU_HEAD_LR, CPU_SPATIAL_CHANNELS, CPU_SPATIAL_GRID = 600, 10, 1e-3, 32, 5


def cpu_preset() -> Config:
    # Front cameras: the smallest size showing a 7 cm object >= 20 px and a 1 cm gripper offset
    # >= 2 px in the grasp window (docs/hardware.md "Front cameras"; tests/test_camera_view.py).
    front = ImageSize(resize=FRONT_RESIZE_CPU, crop=FRONT_CROP_CPU)
    return Config(
        name="cpu",
        data=DataConfig(rgb=front, gelsight=ImageSize(resize=56, crop=48), depth=dc.replace(front), num_workers=1,
                        resize_cache=True),
        # The trunk read at stride 16 (a 5 x 5 map at 84 px, its whole grid kept): where the object
        # sits in the grasp window reaches the head (docs/decisions.md, "Training that converges").
        model=ModelConfig(backbone="efficientnet_lite0", weights="imagenet", freeze_trunk=True, trunk_stride=16,
                          spatial_grid=CPU_SPATIAL_GRID, spatial_channels=CPU_SPATIAL_CHANNELS, head_hidden=256),
        # One thread: what each of Table 1's two runs at once gets on 2 cores, now fixed rather than
        # cores / jobs, so a machine with more cores trains the same sums (issue 15).
        train=TrainConfig(batch_size=32, threads=1, lr=CPU_HEAD_LR, steps=CPU_STEPS, select_every=CPU_SELECT_EVERY),
        evaluate=EvalConfig(jobs=2),
    )


PRESETS = {"cpu": cpu_preset, "gpu": gpu_preset}


def threads_per_job(train: TrainConfig, jobs: int, cpus: int) -> int:
    """Torch threads for one of `jobs` trainings run at once on `cpus` cores: the config's count
    when it gives one (reproducible), else cores / jobs (depends on the machine)."""
    return train.threads or max(1, cpus // max(1, jobs))


def load_config(spec: str = "cpu", overrides=()) -> Config:
    """A preset (cpu, gpu), a file of training/configs by name (tiny, paper) or a YAML file path,
    then `overrides` ('section.key=value' strings)."""
    if spec in PRESETS:
        config = PRESETS[spec]()
    else:
        path = CONFIG_DIR / f"{spec}.yaml" if (CONFIG_DIR / f"{spec}.yaml").is_file() else Path(spec)
        if not path.is_file():
            raise FileNotFoundError(f"config {spec!r} is neither a preset ({', '.join(PRESETS)}), "
                                    f"a file in {CONFIG_DIR} nor a YAML file")
        values = read_yaml(path.read_text(), str(path)) or {}
        if not isinstance(values, dict):
            raise ValueError(f"{path}: expected a YAML mapping")
        preset = values.pop("preset", "gpu")
        if preset not in PRESETS:
            raise ValueError(f"{path}: unknown preset {preset!r} (known: {', '.join(PRESETS)})")
        config = merge(PRESETS[preset](), {"name": values.pop("name", path.stem), **values}, "")
    for text in overrides:
        config = merge(config, parse_override(text), "")
    validate(config)
    return config


def _positive(path: str, value, *, zero_ok: bool = False) -> None:
    finite = not isinstance(value, float) or math.isfinite(value)  # (math.isfinite overflows on huge ints)
    if not (finite and (value >= 0 if zero_ok else value > 0)):
        raise ValueError(f"config {path}: must be {'non-negative' if zero_ok else 'positive'} and finite, "
                         f"got {value}")


def _validate_data(data: DataConfig) -> None:
    for name in ("rgb", "gelsight", "depth"):
        size = getattr(data, name)
        if not 0 < size.crop <= size.resize <= MAX_IMAGE_PX:
            raise ValueError(f"config data.{name}: need 0 < crop <= resize <= {MAX_IMAGE_PX}, got {size}")
        if size.max_shift < -1:
            raise ValueError(f"config data.{name}.max_shift: -1 (the whole margin) or a number of pixels >= 0, "
                             f"got {size.max_shift}")
    for name in ("rgb_camera", "depth_camera"):
        camera = getattr(data, name)
        if len(camera.position_m) != 3 or len(camera.rpy_deg) != 3 or len(camera.fov_deg) != 2:
            raise ValueError(f"config data.{name}: position_m and rpy_deg need 3 values, fov_deg 2, got {camera}")
        if not all(0 < fov < 180 for fov in camera.fov_deg):
            raise ValueError(f"config data.{name}.fov_deg: each in (0, 180) degrees, got {camera.fov_deg}")
    for name in ("crop_x_m", "crop_y_m", "crop_z_m"):
        span = getattr(data, name)
        if len(span) != 2 or not span[0] < span[1]:
            raise ValueError(f"config data.{name}: [low, high] with low < high, got {span}")
    if data.crop_about not in ("grasp", "workspace"):
        raise ValueError(f"config data.crop_about: grasp or workspace, got {data.crop_about!r}")
    _positive("data.grasp_window_m", data.grasp_window_m)
    _positive("data.num_workers", data.num_workers, zero_ok=True)


def validate(config: Config) -> None:
    """Raises ValueError naming the first field of `config` with an impossible value."""
    _validate_data(config.data)
    _positive("model.head_hidden", config.model.head_hidden)
    _positive("model.pose_hidden", config.model.pose_hidden)
    train = config.train
    _positive("train.lr", train.lr)
    _positive("train.lr_decay_factor", train.lr_decay_factor)
    if not 0 <= train.lr_decay_at <= 1:
        raise ValueError(f"config train.lr_decay_at: a fraction of training in [0, 1], got {train.lr_decay_at}")
    for name in ("threads", "bn_recalibration_batches", "seed", "steps", "select_every"):
        _positive(f"train.{name}", getattr(train, name), zero_ok=True)
    _positive("train.views", train.views)
    if (train.steps or train.select_every or train.views > 1) and not config.model.freeze_trunk:  # (frozen.py)
        raise ValueError("config train.steps, train.select_every and train.views train the heads of frozen trunks "
                         "(model.freeze_trunk: true); a trained trunk counts epochs")
    if train.calibration not in CALIBRATION_METHODS:
        raise ValueError(f"config train.calibration: {' or '.join(CALIBRATION_METHODS)}, got {train.calibration!r}")
    if not 0 < train.calibration_fraction < 1:
        raise ValueError(f"config train.calibration_fraction: a fraction of the training objects in (0, 1), "
                         f"got {train.calibration_fraction}")
    if not 0 < config.evaluate.lift_threshold <= 1:
        raise ValueError(f"config evaluate.lift_threshold: a probability in (0, 1], "
                         f"got {config.evaluate.lift_threshold}")
    _positive("evaluate.svm_c", config.evaluate.svm_c)
    _positive("evaluate.jobs", config.evaluate.jobs)
    _positive("evaluate.seed", config.evaluate.seed, zero_ok=True)
    if config.model.backbone not in BACKBONES:
        raise ValueError(f"config model.backbone: one of {', '.join(BACKBONES)}, got {config.model.backbone!r}")
    if config.model.freeze_trunk and config.model.weights == "none":
        raise ValueError("config model.freeze_trunk: a frozen trunk needs trained weights (model.weights imagenet "
                         "or a file); a frozen random trunk is not a recipe")
    _positive("model.spatial_grid", config.model.spatial_grid, zero_ok=True)
    _positive("model.spatial_channels", config.model.spatial_channels)
    if config.model.trunk_stride not in (16, 32):
        raise ValueError(f"config model.trunk_stride: 16 or 32, got {config.model.trunk_stride!r}")
    if config.train.epochs < 1 or config.train.batch_size < 1:
        raise ValueError("config train: epochs and batch_size must be at least 1")
    if config.train.device not in ("auto", "cpu", "cuda"):
        raise ValueError(f"config train.device: auto, cpu or cuda, got {config.train.device!r}")
    if not 0 < config.evaluate.test_fraction < 1 or config.evaluate.splits < 1:
        raise ValueError("config evaluate: need 0 < test_fraction < 1 and splits >= 1")
    if config.evaluate.cross_validation not in CROSS_VALIDATION:
        raise ValueError(f"config evaluate.cross_validation: {' or '.join(CROSS_VALIDATION)}, "
                         f"got {config.evaluate.cross_validation!r}")
    if config.evaluate.cross_validation == "kfold" and config.evaluate.splits < 2:
        raise ValueError(f"config evaluate.splits: k-fold cross-validation needs at least 2 folds, "
                         f"got {config.evaluate.splits}")
    for box_name in ("rgb_crop_box", "depth_crop_box"):
        box = getattr(config.data, box_name)
        if box is not None and (len(box) != 4 or box[0] >= box[2] or box[1] >= box[3]):
            raise ValueError(f"config data.{box_name}: [top, left, bottom, right] with top < bottom, "
                             f"left < right, got {box}")
