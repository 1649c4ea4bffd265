"""The training data pipeline: streaming items, transforms, crop geometry, splits, config."""

import numpy as np
import pytest
import torch

from drake_grasp.dataset import Dataset
from training import config as cfg
from training import transforms
from training.dataset import GraspDataset, make_loader, valid_trials
from training.models import VARIANTS
from training.splits import object_folds, object_splits
from training.synthetic import write_synthetic_dataset

TINY = "tiny"  # training/configs/tiny.yaml


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=40, objects=6, seed=1,
                                   rgb_shape=(45, 80), depth_shape=(27, 32), gelsight_shape=(60, 80),
                                   trials_per_shard=16, invalid_fraction=0.1)


@pytest.fixture(scope="module")
def config():
    return cfg.load_config(TINY)


def test_items_have_the_configured_shapes(data_dir, config):
    trials = valid_trials(Dataset(data_dir))
    item = GraspDataset(data_dir, trials, ["rgb", "depth", "gelsight_left", "gelsight_right", "pose"],
                        config.data, train=True)[(0, 0)]
    assert item["rgb"].shape == (2, 3, 32, 32) and item["rgb"].dtype == np.uint8
    assert item["depth"].shape == (2, 1, 32, 32) and item["depth"].dtype == np.float32
    assert item["gelsight_left"].shape == (3, 32, 32) and item["gelsight_left"].dtype == np.int16
    assert item["pose"].shape == (7,) and item["label"] in (0.0, 1.0)


def test_invalid_trials_are_skipped(data_dir):
    store = Dataset(data_dir)
    trials = valid_trials(store)
    assert 0 < len(trials) < len(store)
    assert set(store.column("label")[trials]) <= {0, 1}


def test_evaluation_transforms_are_deterministic_and_training_ones_seeded(data_dir, config):
    trials = valid_trials(Dataset(data_dir))[:6]
    evaluation = [GraspDataset(data_dir, trials, VARIANTS["tactile_vision"], config.data, train=False)
                  for _ in range(2)]
    for position in range(len(trials)):
        a, b = evaluation[0][(position, 0)], evaluation[1][(position, 7)]  # epoch must not matter
        assert all(np.array_equal(a[k], b[k]) for k in a)
    training = GraspDataset(data_dir, trials, ["rgb"], config.data, train=True, seed=3)
    assert np.array_equal(training[(0, 5)]["rgb"], training[(0, 5)]["rgb"])
    assert any(not np.array_equal(training[(p, 0)]["rgb"], training[(p, 1)]["rgb"]) for p in range(len(trials)))


def test_worker_processes_give_the_same_batches(data_dir, config):
    trials = valid_trials(Dataset(data_dir))
    dataset = GraspDataset(data_dir, trials, ["rgb", "gelsight_left"], config.data, train=True, seed=2)
    batches = []
    for workers in (0, 2):
        loader = make_loader(dataset, batch_size=8, shuffle=True, seed=2, num_workers=workers)
        loader.sampler.set_epoch(1)
        batches.append(list(loader))
    for a, b in zip(*batches):
        assert all(torch.equal(a[k], b[k]) for k in a)


def test_window_and_resize():
    image = np.arange(20 * 30 * 3, dtype=np.uint8).reshape(20, 30, 3)
    centre = transforms.plan_window(10, 8, None)
    assert centre == transforms.Window(1, 1, False)
    out = transforms.resize_crop(image, box=[2, 3, 12, 23], resize=10, crop=8, window=centre)
    assert out.shape == (8, 8, 3)
    flipped = transforms.resize_crop(image, box=[2, 3, 12, 23], resize=10, crop=8,
                                     window=transforms.Window(1, 1, True))
    assert np.array_equal(flipped, out[:, ::-1])


def test_depth_beyond_range_reaches_the_network_as_no_return_not_nan():
    # Drake's depth renderer reports +inf where a ray meets nothing in range (30% of the small
    # study's 512 x 424 frames on 2026-12-15); averaged into the input it made every depth logit NaN.
    depth = np.full((40, 40), 0.8, np.float32)
    depth[:10] = np.inf
    out = transforms.resize_image(depth, box=None, size=8)
    assert np.isfinite(out).all() and out.dtype == np.float32
    assert np.allclose(out[:2], 0.0) and np.allclose(out[-4:], 0.8)
    assert np.isinf(depth[:10]).all()  # the stored frame is untouched


def test_crop_box_from_the_camera_geometry():
    data = cfg.DataConfig(crop_about="workspace")
    top, left, bottom, right = transforms.crop_box(data, "rgb", (180, 320, 3))
    assert 0 <= top < bottom <= 180 and 0 <= left < right <= 320
    # the workspace box, not the whole frame: the table's near corners lie outside it
    assert (bottom - top) * (right - left) < 0.5 * 180 * 320
    far_edge = transforms.project(np.array([[data.crop_x_m[0], 0.0, 0.0]]), data.rgb_camera, 320, 180)[0]
    assert top < far_edge[1] - 10  # reaching above the workspace's far edge, for the gripper
    # the table's centre line projects to the image's centre column (camera at y = -0.05)
    centre = transforms.project(np.array([[0.65, -0.05, 0.0]]), data.rgb_camera, 320, 180)[0]
    assert abs(centre[0] - 160) < 1e-6 and top < centre[1] < bottom
    # a box given in the config wins
    assert transforms.crop_box(cfg.DataConfig(rgb_crop_box=[1, 2, 3, 4]), "rgb", (180, 320, 3)) == [1, 2, 3, 4]
    # the grasp window (the default) is centred where the grasp is, and smaller than the workspace
    grasp = cfg.DataConfig()
    far, near = ([x, 0.0, 0.05, 1, 0, 0, 0] for x in (0.45, 0.65))  # the camera sits at x = 1.28
    box_near, box_far = (transforms.crop_box(grasp, "rgb", (180, 320, 3), pose) for pose in (near, far))
    assert box_near != box_far and box_far[2] < box_near[2]  # farther from the camera: higher in the image
    for g_top, g_left, g_bottom, g_right in (box_near, box_far):
        assert (g_bottom - g_top) * (g_right - g_left) < (bottom - top) * (right - left)


def test_splits_never_share_an_object(data_dir):
    store = Dataset(data_dir)
    trials, objects = valid_trials(store), store.column("object_id")
    splits = object_splits(trials, objects, splits=3, test_fraction=0.34, seed=0)
    assert len(splits) == 3
    for split in splits:
        assert not set(objects[split.train_trials]) & set(objects[split.test_trials])
        assert set(split.test_objects) == set(objects[split.test_trials]) and len(split.test_objects) == 2
        assert sorted(np.concatenate([split.train_trials, split.test_trials]).tolist()) == trials.tolist()
    assert len({split.test_objects for split in splits}) > 1  # the splits differ
    again = object_splits(trials, objects, splits=3, test_fraction=0.34, seed=0)
    assert [s.test_objects for s in again] == [s.test_objects for s in splits]


@pytest.mark.parametrize("objects_count, folds", [(6, 5), (11, 5), (6, 6), (7, 2)])
def test_object_folds_test_every_object_once_and_never_on_both_sides(objects_count, folds):
    """Object-wise k-fold (issue 28): the folds' test objects partition the objects, fold sizes
    differ by at most one object, and no fold trains on an object it tests."""
    rng = np.random.default_rng(objects_count)
    objects = rng.integers(0, objects_count, 90)
    objects[:objects_count] = np.arange(objects_count)  # every object has trials
    trials = np.flatnonzero(rng.random(90) < 0.9)
    trials = np.union1d(trials, np.arange(objects_count))
    splits = object_folds(trials, objects, folds=folds, seed=4)
    assert len(splits) == folds
    tested = [o for split in splits for o in split.test_objects]
    assert sorted(tested) == sorted(set(objects[trials].tolist()))  # each object tested exactly once
    assert max(map(len, (s.test_objects for s in splits))) - min(map(len, (s.test_objects for s in splits))) <= 1
    assert sorted(np.concatenate([s.test_trials for s in splits]).tolist()) == trials.tolist()  # each trial once
    for split in splits:
        assert not set(objects[split.train_trials]) & set(objects[split.test_trials])
        assert sorted(np.concatenate([split.train_trials, split.test_trials]).tolist()) == trials.tolist()
    again = object_folds(trials, objects, folds=folds, seed=4)
    assert [s.test_objects for s in again] == [s.test_objects for s in splits]


@pytest.mark.parametrize("folds", [1, 7])
def test_object_folds_refuse_a_fold_count_the_objects_cannot_fill(folds):
    with pytest.raises(ValueError, match="needs 2 <= folds <= objects; the data has 6 objects"):
        object_folds(np.arange(12), np.arange(12) % 6, folds=folds, seed=0)


def test_config_presets_files_and_overrides(tmp_path):
    cpu = cfg.load_config("cpu")
    assert (cpu.model.backbone, cpu.model.weights, cpu.model.freeze_trunk) == ("efficientnet_lite0", "imagenet", True)
    assert cpu.data.rgb.crop == cfg.FRONT_CROP_CPU and cpu.data.gelsight.crop == 48 and cpu.train.steps > 0
    assert cpu.data.crop_about == "grasp" and cpu.data.depth == cpu.data.rgb
    gpu = cfg.load_config("gpu")  # the paper's procedure from the packaged ImageNet trunk, fine-tuned
    assert (gpu.model.backbone, gpu.model.weights, gpu.model.freeze_trunk) == ("efficientnet_lite0", "imagenet", False)
    assert (gpu.data.rgb.resize, gpu.data.rgb.crop, gpu.train.epochs) == (256, 224, 20)
    assert gpu.train.lr == 1e-4 and gpu.train.lr_decay_at == 0.5 and gpu.train.lr_decay_factor == 0.1
    assert cfg.load_config("paper").model.backbone == "resnet50"  # the paper's own, from torchvision's cache
    assert (cfg.load_config("scratch").model.backbone, cfg.load_config("scratch").model.weights) == ("resnet18", "none")
    with pytest.raises(ValueError, match="frozen random trunk"):
        cfg.load_config("cpu", ["model.weights=none"])
    with pytest.raises(ValueError, match="frozen trunks"):
        cfg.load_config("gpu", ["train.steps=100"])
    with pytest.raises(ValueError, match="cross_validation"):
        cfg.load_config("cpu", ["evaluate.cross_validation=loo"])
    tiny = cfg.load_config(TINY, ["train.epochs=5", "model.weights=/x.pth"])
    assert (tiny.name, tiny.data.gelsight.crop, tiny.train.epochs, tiny.model.weights) == ("tiny", 32, 5, "/x.pth")
    assert cfg.Config.from_dict(tiny.to_dict()) == tiny
    bad = tmp_path / "bad.yaml"
    bad.write_text("preset: cpu\ntrain: {epoch: 3}\n")
    with pytest.raises(ValueError, match="train.epoch"):
        cfg.load_config(str(bad))
    with pytest.raises(FileNotFoundError):
        cfg.load_config(str(tmp_path / "missing.yaml"))
    with pytest.raises(ValueError, match="crop"):
        cfg.load_config("cpu", ["data.rgb.crop=200"])


def test_the_resize_cache_gives_the_same_items(data_dir, config, tmp_path):
    from training.cache import build_cache

    trials = valid_trials(Dataset(data_dir))[::2]
    cache = build_cache(data_dir, trials, config.data, tmp_path / "cache", progress=False)
    modalities = ["rgb", "depth", "gelsight_left", "gelsight_right", "pose"]
    streamed = GraspDataset(data_dir, trials, modalities, config.data, train=True, seed=4)
    cached = GraspDataset(data_dir, trials, modalities, config.data, train=True, seed=4, cache=cache)
    for position in range(len(trials)):
        a, b = streamed[(position, 3)], cached[(position, 3)]
        assert all(np.array_equal(a[k], b[k]) for k in a)
    mtime = (tmp_path / "cache" / "rgb.npy").stat().st_mtime_ns
    build_cache(data_dir, trials, config.data, tmp_path / "cache", progress=False)  # same key: reused
    assert (tmp_path / "cache" / "rgb.npy").stat().st_mtime_ns == mtime
