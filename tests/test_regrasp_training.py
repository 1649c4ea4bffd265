"""Training a regrasp model (training/regrasp.py, issue 32): two examples per paired trial, the
adjusted grasp's and the unchanged one's, the Table 1 frozen-trunk recipe, and a checkpoint that
`drake-grasp evaluate --policy regrasp` loads as an action-conditioned scorer."""

import json
import shutil

import h5py
import numpy as np
import pytest

from drake_grasp.adjustments import AdjustmentRange, apply_adjustment
from drake_grasp.dataset import Dataset
from training.config import load_config
from training.regrasp import paired_trials, ranking, train_regrasp
from training.synthetic import write_synthetic_dataset


def _regrasp_copy(plain, directory, *, rule):
    """The plain dataset as a regrasp one: each trial gets a drawn adjustment and the label `rule`
    gives it (the images, grasps and objects stay the plain trials')."""
    shutil.copytree(plain, directory)
    rng = np.random.default_rng(11)
    half = AdjustmentRange().half_widths()
    for shard in sorted(directory.glob("shard-*.h5")):
        with h5py.File(shard, "a") as f:
            adjustment = rng.uniform(-half, half, size=(len(f["label"]), 5))
            f.create_dataset("regrasp_adjustment", data=adjustment)
            f["label"][...] = rule(adjustment, f["label"][()])
    return directory


@pytest.fixture(scope="module")
def paired_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("regrasp")
    plain = write_synthetic_dataset(root / "plain", trials=48, objects=6, seed=3, rgb_shape=(36, 64),
                                    depth_shape=(53, 64), gelsight_shape=(48, 64), trials_per_shard=16,
                                    invalid_fraction=0.0)
    # The adjusted grasp holds when it moves across the jaws by +y_G, whatever the plain one did.
    regrasp = _regrasp_copy(plain, root / "regrasp",
                            rule=lambda adjustment, label: (adjustment[:, 1] > 0).astype(label.dtype))
    return plain, regrasp


def test_a_regrasp_model_learns_what_the_adjustment_decides_and_loads_as_a_scorer(paired_data, tmp_path):
    from training.scorer import ModelScorer

    plain, regrasp = paired_data
    config = load_config("tiny", ["train.steps=150", "train.select_every=50", "train.lr=0.003"])
    metrics = train_regrasp(plain_dir=plain, regrasp_dir=regrasp, variant="regrasp_tactile", out_dir=tmp_path,
                            config=config, seed=0)
    assert metrics["paired_trials"] == 48 and metrics["examples"] == 2 * metrics["fit_trials"]
    scorer = ModelScorer.from_run(tmp_path, device="cpu")
    assert scorer.rates_adjustments and scorer.variant == "regrasp_tactile"
    store = Dataset(regrasp)
    images = store.read(0, ["gelsight_left/ta", "gelsight_left/tb", "gelsight_right/ta", "gelsight_right/tb"])
    ta = {side: images[f"{side}/ta"] for side in ("gelsight_left", "gelsight_right")}
    tb = {side: images[f"{side}/tb"] for side in ("gelsight_left", "gelsight_right")}
    toward, away = np.zeros((1, 5)), np.zeros((1, 5))
    toward[0, 1], away[0, 1] = 0.008, -0.008
    rated = scorer.rate_adjustments(ta, tb, None, np.vstack([np.zeros((1, 5)), toward, away]))
    assert rated.shape == (3,)
    assert rated[0] == pytest.approx(scorer.score(ta, tb), abs=1e-6)  # no change is the grasp as it is
    assert rated[1] > 0.7 > 0.3 > rated[2]  # it learnt the side the adjustment decides
    held = metrics["held_out"]
    assert held["pairs_that_differ"] > 0 and held["ranking_accuracy"] > 0.7


def test_datasets_that_do_not_pair_are_refused(paired_data, tmp_path):
    plain, regrasp = paired_data
    with pytest.raises(ValueError, match="not a regrasp dataset"):
        paired_trials(Dataset(plain), Dataset(plain))
    other = write_synthetic_dataset(tmp_path / "other", trials=48, objects=6, seed=4, rgb_shape=(36, 64),
                                    depth_shape=(53, 64), gelsight_shape=(48, 64), trials_per_shard=16,
                                    invalid_fraction=0.0)
    with pytest.raises(ValueError, match="first grasp"):
        paired_trials(Dataset(other), Dataset(regrasp))


def test_ranking_counts_only_the_trials_whose_two_grasps_ended_differently():
    logits = np.array([2.0, -1.0, 0.5, 1.0, 0.0, 0.0])  # (adjusted, unchanged) per trial
    labels = np.array([1.0, 0.0, 1.0, 0.0, 1.0, 1.0])  # trial 0 and 1 differ, trial 2 does not
    result = ranking(logits, labels)
    assert result["pairs_that_differ"] == 2 and result["ordered_rightly"] == 1 and result["ranking_accuracy"] == 0.5


def test_a_regrasp_model_without_its_regrasp_data_is_one_error_line(paired_data, tmp_path, capsys):
    from drake_grasp.cli import main

    plain, _ = paired_data
    assert main(["train", "--data", str(plain), "--model", "regrasp_tactile", "--out", str(tmp_path), "--quiet"]) == 2
    assert "--regrasp-data goes with a regrasp model" in capsys.readouterr().err


@pytest.mark.slow
def test_evaluate_with_the_regrasp_policy_is_deterministic_whatever_the_workers(paired_data, tmp_path,
                                                                                 fast_scenario_file):
    """`drake-grasp evaluate --policy regrasp` on a trained regrasp model: one worker and two give
    the same trials, and a finished evaluation is reused, not rerun."""
    from drake_grasp.cli import main
    from drake_grasp.objects import catalog

    plain, regrasp = paired_data
    run = tmp_path / "run"
    assert main(["train", "--data", str(plain), "--regrasp-data", str(regrasp), "--model", "regrasp_tactile_vision",
                 "--out", str(run), "--config", "tiny", "--quiet"]) == 0
    rigid = next(i.id for i in catalog() if i.split == "heldout" and not i.compliant and i.fits_gripper)
    common = ["evaluate", "--model", str(run), "--policy", "regrasp", "--regrasps", "1", "--threshold", "0.99",
              "--objects", rigid, "--trials-per-object", "2", "--seed", "3", "--scenario", str(fast_scenario_file),
              "--no-progress", "--json"]
    for workers, folder in (("1", "one"), ("2", "two")):
        assert main(common + ["--workers", workers, "--out", str(tmp_path / "evaluations" / folder)]) == 0
    one, two = (tmp_path / "evaluations" / name for name in ("one", "two"))
    outcomes = [json.loads(line) for line in (one / "trials.jsonl").read_text().splitlines()]
    strip = {"wall_s", "score_s"}
    same = [[{k: v for k, v in json.loads(line).items() if k not in strip}
             for line in (folder / "trials.jsonl").read_text().splitlines()] for folder in (one, two)]
    assert same[0] == same[1]
    assert all(o["attempts"] <= 2 for o in outcomes)  # at most one regrasp, then the lift
    regrasped = [o for o in outcomes if o["attempts"] == 2]
    for o in regrasped:  # the regrasp moves the first grasp as advised, in its gripper frame
        step = np.asarray(o["thetas"][1]) - np.asarray(o["thetas"][0])
        expected = apply_adjustment(o["thetas"][0], o["advice"][0][1:]) - np.asarray(o["thetas"][0])
        assert np.all(np.abs(step[[0, 1, 2, 4]]) <= np.abs(expected[[0, 1, 2, 4]]) + 1e-9)  # or less, at a bound
    summary = json.loads((one / "evaluation.json").read_text())
    assert summary["name"] == "regrasp_tactile_vision+regrasp" and summary["scheme"]["policy"] == "regrasp"
    stamp = (one / "trials.jsonl").stat().st_mtime_ns
    assert main(common + ["--workers", "1", "--out", str(one)]) == 0
    assert (one / "trials.jsonl").stat().st_mtime_ns == stamp  # reused


def test_regrasp_models_train_on_frozen_trunks_under_every_preset():
    from training.regrasp import frozen_trunk_config

    cpu, gpu = load_config("cpu"), load_config("gpu")
    assert frozen_trunk_config(cpu) is cpu  # frozen already: the same recipe as Table 1's
    assert not gpu.model.freeze_trunk and frozen_trunk_config(gpu).model.freeze_trunk
    assert frozen_trunk_config(gpu).model.backbone == gpu.model.backbone
