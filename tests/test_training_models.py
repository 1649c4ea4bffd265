"""The Table 1 networks: shapes, weight sharing, ImageNet loading, the schedule, the SVM baseline."""

import dataclasses as dc

import numpy as np
import pytest
import torch

from training import models
from training.config import load_config
from training.epochs import lr_at
from training.svm import fit_svm, indentation, svm_accuracy

B, S = 3, 32


def _batch(seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "rgb": torch.randint(0, 256, (B, 2, 3, S, S), dtype=torch.uint8, generator=g),
        "depth": torch.rand((B, 2, 1, S, S), generator=g) + 0.5,
        "gelsight_left": torch.randint(-255, 256, (B, 3, S, S), generator=g).to(torch.int16),
        "gelsight_right": torch.randint(-255, 256, (B, 3, S, S), generator=g).to(torch.int16),
        "pose": torch.rand((B, 7), generator=g),
        "label": torch.tensor([0.0, 1.0, 1.0]),
    }


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    # Two OpenMP threads stall badly when another process holds one of this machine's two cores.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def model_config():
    """A trained trunk (the architecture tests): the tiny config's sizes, ResNet-18 from scratch."""
    return dc.replace(load_config("tiny").model, backbone="resnet18", weights="none", freeze_trunk=False,
                      spatial_grid=0, trunk_stride=32)


@pytest.mark.parametrize("variant", list(models.VARIANTS))
def test_every_variant_gives_one_logit_per_trial(variant, model_config):
    torch.manual_seed(0)
    net = models.GraspNet(variant, model_config)
    logits = net(_batch())
    assert logits.shape == (B,)
    logits.sum().backward()  # every parameter the variant owns takes part
    assert all(p.grad is not None for p in net.parameters())
    trunk = {"rgb": 2 * 512, "depth": 2 * 512, "gelsight_left": 512, "gelsight_right": 512, "pose": 16}
    assert net.head[0].in_features == sum(trunk[m] for m in models.VARIANTS[variant])


@pytest.mark.parametrize("variant", ["tactile_vision", "vision_pose"])
def test_frozen_imagenet_trunks_train_only_the_rest(variant):
    config = load_config("cpu").model  # EfficientNet-Lite0 from the packaged ImageNet file, frozen
    net = models.GraspNet(variant, config)
    trunk = net.frozen_trunks()[0]
    before = {k: v.clone() for k, v in trunk.state_dict().items()}
    net.train()
    assert not trunk.training  # its BatchNorm keeps ImageNet's statistics
    logits = net(_large_batch() | {"pose": _batch()["pose"]})
    logits.sum().backward()
    assert all(p.grad is None for t in net.frozen_trunks() for p in t.parameters())
    assert all(p.grad is not None for p in net.parameters() if p.requires_grad)
    assert all(torch.equal(before[k], v) for k, v in trunk.state_dict().items())  # nothing moved
    # Each camera frame and each pad: 32 channels on the 5 x 5 grid (the stride-16 map is 5 x 5 at
    # 84 px and 3 x 3 at the pads' 48 px, pooled to 5 x 5).
    width = {"tactile_vision": 2 * 800 + 2 * 800, "vision_pose": 2 * 800 + config.pose_hidden}[variant]
    assert net.head[0].in_features == width


def test_the_stride_16_trunk_is_the_imagenet_network_cut_after_its_eleventh_block():
    """LiteTrunk(16) keeps the ImageNet weights of the blocks it runs and gives their output: a 5 x 5
    map of 112 channels at 84 px, twice the resolution of the last map (2 x 2 at 84 px)."""
    torch.manual_seed(0)
    image = torch.randn(1, 3, 84, 84)
    cut, features = models.backbone("efficientnet_lite0", "imagenet", stride=16)
    whole, _ = models.backbone("efficientnet_lite0", "imagenet")
    cut.eval(), whole.eval()
    with torch.no_grad():
        x = whole.net._swish(whole.net._bn0(whole.net._conv_stem(image)))
        for block in whole.net._blocks[:models.LITE0_STRIDE16_BLOCKS]:
            x = block(x, drop_connect_rate=None)
        assert features == 112 and cut(image).shape == (1, 112, 5, 5) and whole(image).shape[-2:] == (2, 2)
        assert torch.allclose(cut(image), x)


def _large_batch():
    g = torch.Generator().manual_seed(1)
    return {"rgb": torch.randint(0, 256, (B, 2, 3, 84, 84), dtype=torch.uint8, generator=g),
            "gelsight_left": torch.randint(-255, 256, (B, 3, 48, 48), generator=g).to(torch.int16),
            "gelsight_right": torch.randint(-255, 256, (B, 3, 48, 48), generator=g).to(torch.int16)}


def test_a_spatial_reader_keeps_where_a_feature_is_and_global_pooling_does_not():
    torch.manual_seed(0)
    left, right = torch.zeros(1, 4, 3, 3), torch.zeros(1, 4, 3, 3)
    left[0, :, 1, 0], right[0, :, 1, 2] = 1.0, 1.0  # the same feature, in another cell
    pooled = models.MapReader(4, grid=0, channels=8)
    assert torch.equal(pooled(left), pooled(right))
    spatial = models.MapReader(4, grid=3, channels=8)
    with torch.no_grad():
        spatial.reduce[0].weight.fill_(1.0)
        spatial.reduce[0].bias.zero_()
    assert spatial(left).shape == (1, 8 * 9) and not torch.equal(spatial(left), spatial(right))


def test_the_packaged_imagenet_file_is_the_pinned_one(monkeypatch):
    from training import pretrained

    state = pretrained.load_packaged("efficientnet_lite0")
    trunk = models.backbone("efficientnet_lite0", "imagenet")[0]
    assert torch.equal(models.first_convolution(trunk).weight, state["_conv_stem.weight"])
    assert not torch.equal(models.first_convolution(models.backbone("efficientnet_lite0")[0]).weight,
                           state["_conv_stem.weight"])  # 'none' is from scratch
    monkeypatch.setitem(pretrained.PACKAGED, "efficientnet_lite0",
                        {**pretrained.PACKAGED["efficientnet_lite0"], "sha256": "0" * 64})
    with pytest.raises(pretrained.WeightsError, match="not the pinned"):
        pretrained.load_packaged("efficientnet_lite0")


def test_resnet50_as_in_the_paper(model_config):
    net = models.GraspNet("tactile_vision", dc.replace(model_config, backbone="resnet50")).eval()
    assert net.head[0].in_features == 4 * 2048
    with torch.no_grad():
        assert net(_batch()).shape == (B,)


def test_weights_are_shared_within_a_modality(model_config):
    net = models.GraspNet("tactile_vision", model_config)
    trunks = [name for name, module in net.named_children() if isinstance(module, torch.nn.Module)]
    # One trunk per camera, one for the pads.
    assert sorted(trunks) == ["head", "readers", "tactile", "tactile_reader", "trunks"]
    assert list(net.trunks) == ["rgb"]
    trunk = sum(p.numel() for p in models.backbone("resnet18")[0].parameters())
    head = sum(p.numel() for p in net.head.parameters())
    assert sum(p.numel() for p in net.parameters()) == 2 * trunk + head  # not 4 trunks for 4 images


def test_missing_imagenet_weights_give_a_clear_error(tmp_path, monkeypatch, model_config):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="ImageNet weights for resnet18 not found.*nothing is downloaded"):
        models.GraspNet("vision", dc.replace(model_config, weights="imagenet"))
    with pytest.raises(FileNotFoundError, match="nope.pth"):
        models.GraspNet("vision", dc.replace(model_config, weights=str(tmp_path / "nope.pth")))


def test_imagenet_weights_load_from_torchvision_cache(tmp_path, monkeypatch, model_config):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    path = models.imagenet_weights_path("resnet18")
    assert path.parent == tmp_path / "hub" / "checkpoints"
    path.parent.mkdir(parents=True)
    torch.manual_seed(42)
    import torchvision

    reference = torchvision.models.resnet18(weights=None)
    state = reference.state_dict()  # as the real file has, the classifier included
    torch.save(state, path)
    net = models.GraspNet("tactile", dc.replace(model_config, weights="imagenet"))
    assert torch.equal(models.first_convolution(net.tactile).weight, reference.conv1.weight)


def test_learning_rate_drops_tenfold_halfway():
    rates = [lr_at(step, 100, lr=1e-4) for step in range(100)]
    assert rates[:50] == [1e-4] * 50 and all(abs(r - 1e-5) < 1e-20 for r in rates[50:])


def test_indentation_feature_and_svm_baseline():
    ta = np.zeros((4, 5, 3), np.uint8)
    tb = ta.copy()
    tb[0, 0] = (30, 60, 90)  # one pixel, mean over channels 60
    assert indentation(ta, tb) == pytest.approx(60 / 20)
    assert indentation(tb, ta) == indentation(ta, tb)
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 2, 200)
    features = rng.normal(0, 1, (200, 2)) + 6.0 * labels[:, None]  # linearly separable with margin
    model = fit_svm(features[:150], labels[:150])
    assert svm_accuracy(model, features[150:], labels[150:]) == 1.0
    constant = fit_svm(features[:5], np.ones(5))  # one class only: predicts it
    assert svm_accuracy(constant, features[:5], np.ones(5)) == 1.0
