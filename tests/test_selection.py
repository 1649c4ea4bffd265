"""Grasp selection (docs/decisions.md, "Closed-loop grasp selection"): the selector's loop, its cap
and threshold, determinism and pairing, the model in the loop on a tiny trained network, the
evaluation runner and its commands."""

import argparse
import dataclasses as dc
import json
import pickle

import numpy as np
import pytest

# Loaded before any simulation renders: importing torchvision (which loads triton's LLVM) after
# the renderer has loaded its own crashes the process (seen with drake 1.51.1 / torch 2.14.1).
import torchvision  # noqa: F401

from drake_grasp.collection.perception import CylinderFit
from drake_grasp.collection.planner import XY_SIGMA_M
from drake_grasp.collection.portable import portable
from drake_grasp.controllers import Mode
from drake_grasp.motion import REST_POSITIONS
from drake_grasp.objects import catalog
from drake_grasp.scenario import load_scenario
from drake_grasp.selection.proposers import (
    CrossEntropyProposer,
    RandomProposer,
    elite_gaussian,
    theta_bounds,
)
from drake_grasp.selection.selector import ProposedGrasps, proposal_rng, reobserved_fit
from drake_grasp.selection.world import EvalTrialSpec, EvaluationWorld, planar_displacement


def _rigid_object() -> str:
    return next(info.id for info in catalog() if info.split == "heldout" and not info.compliant and info.fits_gripper)


def _scenario(fast_scenario_yaml):
    """The fast test scenario (conftest.py: one closure in about a second) on a rigid held-out object."""
    scenario = load_scenario(data=fast_scenario_yaml)
    scenario.object = dc.replace(scenario.object, catalog_id=_rigid_object(), file="")
    return scenario


class ScriptedScorer:
    """A stand-in model: the k-th closure of a trial gets scores[k] (the last one repeated)."""

    modalities = ("rgb", "gelsight_left", "gelsight_right")
    variant = "scripted"

    def __init__(self, scores):
        self.scores, self.calls, self.shapes = list(scores), 0, []

    def score(self, ta, tb, pose):
        self.shapes.append({key: (ta[key].shape, tb[key].shape) for key in ta})
        value = self.scores[min(self.calls, len(self.scores) - 1)]
        self.calls += 1
        return value


@pytest.fixture(scope="module", autouse=True)
def _restore_torch_threads():
    """The model in the loop sets torch to one thread for the process; give later tests theirs back."""
    import torch

    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def baseline_world(fast_scenario_yaml):
    return EvaluationWorld(_scenario(fast_scenario_yaml))


@pytest.fixture(scope="module")
def scripted(fast_scenario_yaml):
    scorer = ScriptedScorer([0.0])
    return scorer, EvaluationWorld(_scenario(fast_scenario_yaml), scorer=scorer, max_attempts=3)


@pytest.fixture(scope="module")
def scripted_keeping_fit(fast_scenario_yaml, scripted):
    """The scripted scheme without re-observation: every proposal aims at the Ta fit."""
    scorer, _ = scripted
    return scorer, EvaluationWorld(_scenario(fast_scenario_yaml), scorer=scorer, max_attempts=3, reobserve=False)


def _run(world, scorer, scores, spec, threshold=0.9, max_attempts=3):
    scorer.scores, scorer.calls = list(scores), 0
    world.threshold, world.max_attempts = threshold, max_attempts
    return world.run(spec)


# ---- the loop ---------------------------------------------------------------------------------

def test_baseline_lifts_its_first_proposal(baseline_world):
    spec = EvalTrialSpec(_rigid_object(), 0, seed=5)
    outcome = baseline_world.run(spec)
    assert outcome.status == "lifted" and outcome.attempts == 1 and outcome.scores == [None]
    world = baseline_world.world
    state = world.state()
    assert state.mode == Mode.DONE
    # The lifted grasp is proposal 0 of the trial's stream: the data-collection draw.
    planner = world.machine.source.planner
    expected = planner.draw_theta(state.fit, proposal_rng(world.machine.trial_words(world.machine_context()), 0))
    np.testing.assert_allclose(outcome.thetas[0], expected)
    assert outcome.lift_height_m == outcome.lift_height_m  # measured (not NaN)


def test_a_model_that_rejects_everything_ends_at_the_cap(scripted):
    scorer, world = scripted
    outcome = _run(world, scorer, [0.0], EvalTrialSpec(_rigid_object(), 1, seed=5), max_attempts=3)
    assert outcome.status == "gave_up" and not outcome.success
    assert outcome.attempts == 3 and outcome.scores == [0.0, 0.0, 0.0]
    assert len({tuple(t) for t in outcome.thetas}) == 3  # a fresh proposal each time
    # The model saw Ta and Tb of the modalities it reads, at the rendered sizes.
    assert scorer.shapes[0]["rgb"] == ((36, 64, 3), (36, 64, 3))
    assert scorer.shapes[0]["gelsight_left"] == ((48, 64, 3), (48, 64, 3))


def test_the_threshold_is_honoured(scripted):
    scorer, world = scripted
    spec = EvalTrialSpec(_rigid_object(), 2, seed=5)
    strict = _run(world, scorer, [0.5, 0.95], spec, threshold=0.9, max_attempts=5)
    assert strict.status == "lifted" and strict.attempts == 2 and strict.scores == [0.5, 0.95]
    lenient = _run(world, scorer, [0.5, 0.95], spec, threshold=0.5, max_attempts=5)  # "at least" the threshold
    assert lenient.status == "lifted" and lenient.attempts == 1
    # Same trial, same stream: the two schemes' first proposals coincide, so trials are paired.
    np.testing.assert_array_equal(strict.thetas[0], lenient.thetas[0])
    assert strict.placement == lenient.placement


def test_the_same_seed_gives_the_same_trial(scripted, baseline_world):
    scorer, world = scripted
    spec = EvalTrialSpec(_rigid_object(), 3, seed=8)
    first = _run(world, scorer, [0.2, 0.95], spec, max_attempts=4)
    _run(world, scorer, [0.0], EvalTrialSpec(_rigid_object(), 4, seed=8), max_attempts=1)  # anything in between
    again = _run(world, scorer, [0.2, 0.95], spec, max_attempts=4)
    for key in ("status", "success", "attempts", "scores", "thetas", "lift_height_m", "placement", "sim_s"):
        assert getattr(first, key) == getattr(again, key), key
    # Another scheme on the same spec meets the object in the same pose, with the same first proposal.
    baseline = baseline_world.run(spec)
    assert baseline.placement == first.placement
    np.testing.assert_array_equal(baseline.thetas[0], first.thetas[0])
    assert EvalTrialSpec(_rigid_object(), 3, seed=9).placement() != spec.placement()


def test_the_grasp_machine_holds_rest_until_its_first_update(scripted):
    _, world = scripted
    machine = world.world.machine
    context = machine.CreateDefaultContext()
    machine.GetInputPort("wsg_state").FixValue(context, [0.1, 0.0])
    machine.GetInputPort("wsg_force").FixValue(context, [0.0])
    np.testing.assert_array_equal(machine.GetOutputPort("arm_position").Eval(context), REST_POSITIONS)
    assert machine.GetOutputPort("wsg_position").Eval(context)[0] == pytest.approx(0.10)
    assert machine.judge_settings(context) == (0.9, 3)
    with pytest.raises(ValueError, match="threshold"):
        machine.set_judge(context, 1.5, 3)


def _retreat_ends_and_approach_starts(world, spec, scorer, scores, max_attempts):
    """Runs a trial and records, per re-approach, the arm at the end of the retreat and at the
    start of the approach, and the object's pose then."""
    seen, previous = [], {"mode": None}
    station = world.station
    original = world.world.advance_until

    def advance(stop, t_max):
        def watching(state):
            context = world.world.context
            if previous["mode"] == Mode.RETREAT and state.mode == Mode.APPROACH:
                plant_context = station.plant_context(context)
                seen.append({"arm": station.plant.GetPositions(plant_context, station.sawyer).copy(),
                             "q_pregrasp": state.plan.q_pregrasp,
                             "object": station.object_pose(context).translation().copy()})
            previous["mode"] = state.mode
            return stop(state)
        return original(watching, t_max)

    world.world.advance_until = advance
    try:
        outcome = _run(world, scorer, scores, spec, max_attempts=max_attempts)
    finally:
        world.world.advance_until = original
    return outcome, seen


def test_the_move_over_between_closures_is_skipped_unless_transit_is_simulated(scripted_keeping_fit,
                                                                               fast_scenario_yaml):
    scorer, world = scripted_keeping_fit
    spec = EvalTrialSpec(_rigid_object(), 5, seed=5)
    skipped, skipped_seen = _retreat_ends_and_approach_starts(world, spec, scorer, [0.0, 0.0, 0.95], 3)
    scenario = _scenario(fast_scenario_yaml)
    scenario.procedure = dc.replace(scenario.procedure, simulate_transit=True)
    simulated_world = EvaluationWorld(scenario, scorer=scorer, max_attempts=3, reobserve=False)
    simulated, simulated_seen = _retreat_ends_and_approach_starts(simulated_world, spec, scorer, [0.0, 0.0, 0.95], 3)
    assert skipped.status == simulated.status == "lifted" and skipped.attempts == simulated.attempts == 3
    assert skipped.thetas == simulated.thetas  # the same proposals: the stream does not see the transit
    assert len(skipped_seen) == len(simulated_seen) == 2
    for jump, move in zip(skipped_seen, simulated_seen):
        # Skipped: the retreat ends at the old pre-grasp pose, far from the new one (the arm is
        # then put there). Simulated: the retreat itself went over to the new pre-grasp pose.
        assert np.max(np.abs(jump["arm"] - jump["q_pregrasp"])) > 0.05
        np.testing.assert_allclose(move["arm"], move["q_pregrasp"], atol=0.02)
        # The move over touches nothing: the object is where it was either way.
        np.testing.assert_allclose(jump["object"], move["object"], atol=1e-3)
    assert skipped.sim_s < simulated.sim_s - 0.2  # two moves over not simulated
    assert abs(skipped.lift_height_m - simulated.lift_height_m) < 0.01


# ---- re-observing between closures ---------------------------------------------------------------

def test_a_fresh_fit_replaces_the_one_in_use_only_when_its_centre_moved_more_than_the_proposal_spread():
    current = CylinderFit(x=0.55, y=0.0, radius=0.03, top_z=0.08, n_points=100)
    near = dc.replace(current, x=0.55 + 0.6 * XY_SIGMA_M, y=0.6 * XY_SIGMA_M, radius=0.031)  # 0.85 sigma
    far = dc.replace(current, x=0.55 + 0.8 * XY_SIGMA_M, y=0.8 * XY_SIGMA_M)  # 1.13 sigma
    fit, shift, refit = reobserved_fit(current, near)
    assert fit is current and not refit and shift == pytest.approx(0.6 * np.sqrt(2) * XY_SIGMA_M)
    fit, shift, refit = reobserved_fit(current, far)
    assert fit is far and refit and shift == pytest.approx(0.8 * np.sqrt(2) * XY_SIGMA_M)

    class _Planner:  # what ProposedGrasps asks of the planner: a fit of the image it is given
        def fit(self, depth_image):
            return depth_image

    source = ProposedGrasps(_Planner(), RandomProposer(_Planner()))
    assert source.reobserves and not ProposedGrasps(_Planner(), None, reobserve=False).reobserves
    fit, report = source.reobserve(current, far, 2)
    assert fit is far and report.refit and report.after_attempt == 2
    fit, report = source.reobserve(current, near, 1)
    assert fit is current and not report.refit and report.fit_shift_m == pytest.approx(shift * 0.75)


def test_planar_displacement_is_distance_and_wrapped_yaw_change():
    from pydrake.math import RigidTransform, RollPitchYaw

    a = RigidTransform(RollPitchYaw(0, 0, 3.0), [0.5, 0.1, 0.02])
    b = RigidTransform(RollPitchYaw(0.1, 0, -3.0), [0.53, 0.14, 0.05])  # tipped, raised, turned through pi
    shift, yaw = planar_displacement(a, b)
    assert shift == pytest.approx(0.05)
    assert yaw == pytest.approx(2 * np.pi - 6.0, abs=1e-9)  # +0.28 rad across the wrap, not -6


def test_each_closure_logs_the_objects_displacement_and_each_release_a_reobservation(scripted, scripted_keeping_fit):
    scorer, world = scripted
    spec = EvalTrialSpec(_rigid_object(), 6, seed=5)
    outcome = _run(world, scorer, [0.0, 0.0, 0.95], spec, max_attempts=3)
    assert outcome.status == "lifted" and outcome.attempts == 3
    assert len(outcome.object_shift_m) == len(outcome.object_yaw_change_rad) == 3
    assert all(0.0 <= d < 0.2 for d in outcome.object_shift_m)
    assert all(-np.pi < a <= np.pi for a in outcome.object_yaw_change_rad)
    # The scene was re-imaged after each rejected closure, the arm out of the camera's view.
    assert [r["after_attempt"] for r in outcome.reobservations] == [1, 2]
    assert all(r["fit_shift_m"] >= 0 and r["refit"] == (r["fit_shift_m"] > XY_SIGMA_M)
               for r in outcome.reobservations)
    # Until the first re-fit the proposals are those of the scheme that keeps the Ta fit.
    keeping = _run(scripted_keeping_fit[1], scorer, [0.0, 0.0, 0.95], spec, max_attempts=3)
    assert keeping.reobservations == [] and len(keeping.object_shift_m) == 3
    first_refit = next((r["after_attempt"] for r in outcome.reobservations if r["refit"]), 3)
    assert outcome.thetas[:first_refit] == keeping.thetas[:first_refit]
    assert outcome.object_shift_m[0] == pytest.approx(keeping.object_shift_m[0], abs=1e-9)


# ---- proposers --------------------------------------------------------------------------------

class _Prior:
    def draw_theta(self, fit, rng):
        return np.array([fit.x, fit.y, 0.03, rng.uniform(0, np.pi), rng.uniform(5, 35)])


def test_cross_entropy_search_concentrates_on_the_best_scored_grasps():
    fit = CylinderFit(x=0.55, y=0.0, radius=0.03, top_z=0.08, n_points=100)
    proposer = CrossEntropyProposer(_Prior())
    good = np.array([0.56, 0.01, 0.05, 0.2, 30.0])
    history = [(good + [0, 0, 0, 0, d], 0.8 - 0.01 * d) for d in range(3)]
    history += [(np.array([0.54, -0.02, 0.02, 2.0, 6.0]), 0.05)] * 3
    draws = np.stack([proposer.propose(fit, history, np.random.default_rng([1, k])) for k in range(200)])
    low, high = theta_bounds(fit)
    assert np.all(draws >= low - 1e-12) and np.all(draws <= high + 1e-12)
    near = np.mean(np.abs(draws[:, 4] - 31.0) < 6.0)
    assert near > 0.7  # mostly around the elite's force; the rest are exploration draws
    # Before it has enough scored attempts it is the random search, draw for draw.
    random_search = RandomProposer(_Prior())
    np.testing.assert_array_equal(proposer.propose(fit, history[:2], np.random.default_rng(3)),
                                  random_search.propose(fit, history[:2], np.random.default_rng(3)))


def test_elite_gaussian_averages_phi_on_the_half_turn_circle():
    scored = [(np.array([0, 0, 0, 0.05, 10.0]), 1.0), (np.array([0, 0, 0, np.pi - 0.05, 12.0]), 0.9)]
    mean, std = elite_gaussian(scored, 2, np.zeros(5))
    assert min(mean[3], np.pi - mean[3]) < 1e-9 and std[3] == pytest.approx(0.05, rel=1e-2)
    assert mean[4] == pytest.approx(11.0)


# ---- the real model path ----------------------------------------------------------------------


def test_model_inputs_are_the_training_evaluation_inputs(tiny_tactile_vision_run):
    from drake_grasp.dataset import Dataset
    from training.dataset import GraspDataset, valid_trials
    from training.models import VARIANTS
    from training.scorer import ModelScorer, model_inputs

    data, run = tiny_tactile_vision_run
    scorer = ModelScorer.from_run(run, "cpu")
    store = Dataset(data)
    trial = int(valid_trials(store)[0])
    keys = ["rgb/ta", "rgb/tb", "depth/ta", "depth/tb", "gelsight_left/ta", "gelsight_left/tb",
            "gelsight_right/ta", "gelsight_right/tb", "gripper_pose_tb"]
    raw = store.read(trial, keys)
    modalities = VARIANTS["vision_pose"] + ("depth", "gelsight_left", "gelsight_right")
    ta = {m: raw[f"{m}/ta"] for m in ("rgb", "depth", "gelsight_left", "gelsight_right")}
    tb = {m: raw[f"{m}/tb"] for m in ta}
    mine = model_inputs(modalities, scorer.config.data, ta, tb, raw["gripper_pose_tb"])
    item = GraspDataset(data, [trial], modalities, scorer.config.data, train=False)[0]
    for key in modalities:
        np.testing.assert_array_equal(mine[key], item[key], err_msg=key)
        assert mine[key].dtype == item[key].dtype
    probability = scorer.score(ta, tb, raw["gripper_pose_tb"])
    assert 0.0 <= probability <= 1.0 and scorer.calls == 1


def test_the_real_model_runs_in_the_loop(tiny_tactile_vision_run, fast_scenario_yaml, tmp_path):
    from drake_grasp.selection.runner import EvaluationPlan, Scheme, evaluate, read_outcomes
    from training.scorer import CHECKPOINTS

    _, run = tiny_tactile_vision_run
    plan = EvaluationPlan(object_ids=(_rigid_object(),), trials_per_object=1, seed=5,
                          scenario_yaml=fast_scenario_yaml)
    scheme = Scheme(str(run), threshold=0.0, max_attempts=2, loader=CHECKPOINTS)
    summary = evaluate(plan, scheme, tmp_path, workers=1, progress=False)
    assert summary["trials"] == 1 and summary["mean_attempts"] == 1.0  # threshold 0 accepts the first closure
    outcome = read_outcomes(tmp_path)[0]
    assert outcome["status"] == "lifted" and 0.0 <= outcome["scores"][0] <= 1.0 and outcome["score_s"] > 0
    assert summary["name"] == "tactile_vision"
    assert set(summary) >= {"per_object", "total_success", "mean_attempts", "wall_seconds"}
    # A finished folder with the same plan and scheme is reused, not simulated again.
    assert evaluate(plan, scheme, tmp_path, progress=False) == summary


def test_a_model_scheme_gets_its_scorer_from_an_injected_loader_that_pickles(tiny_tactile_vision_run):
    """The selection package never imports training: a scheme is handed the loader, and spawned
    workers receive it with the scheme."""
    from drake_grasp.selection.runner import Scheme
    from training.scorer import CHECKPOINTS, CheckpointLoader

    _, run = tiny_tactile_vision_run
    with pytest.raises(ValueError, match="loader"):
        Scheme(str(run))
    with pytest.raises(FileNotFoundError, match="checkpoint.safetensors"):
        Scheme(str(run / "nothing"), loader=CHECKPOINTS)
    scheme = Scheme(str(run), proposer="cem", loader=CHECKPOINTS)
    copy = pickle.loads(pickle.dumps(scheme))
    assert copy == scheme and isinstance(copy.loader, CheckpointLoader)
    assert copy.variant() == "tactile_vision" and copy.name() == "tactile_vision+cem"
    assert set(scheme.to_dict()) == {"model", "proposer", "threshold", "max_attempts", "device", "reobserve",
                                     "probability", "policy", "regrasps"}
    assert scheme.identity()["model"] != str(run)  # the checkpoint's hash, not its path
    # The paper's selection is identified as before the regrasp policy existed (issue 32).
    assert set(scheme.identity()) == {"model", "proposer", "threshold", "max_attempts", "reobserve"}


def test_the_paper_rule_thresholds_the_plain_sigmoid(tiny_tactile_vision_run):
    """Table 2 under both rules (issue 28): a "raw" scheme's scorer divides by no temperature, is
    another scheme (its own folder and identity), and says so in its label; the calibrated scheme's
    identity is what it was before the rule existed, so finished evaluations are still reused."""
    from drake_grasp.pool import worker_state
    from drake_grasp.selection.runner import Scheme, _scorer
    from drake_grasp.selection.table2 import label
    from training.checkpoint import read_meta, temperature
    from training.scorer import CHECKPOINTS

    _, run = tiny_tactile_vision_run
    calibrated = Scheme(str(run), loader=CHECKPOINTS)
    raw = Scheme(str(run), probability="raw", loader=CHECKPOINTS)
    assert raw.name() == "tactile_vision+raw" and calibrated.name() == "tactile_vision"
    assert "probability" not in calibrated.identity() and raw.identity()["probability"] == "raw"
    assert label(raw.name()).endswith("plain sigmoid (the paper's rule)")
    # The rule reaches the loader (a recording stand-in for training.scorer.CHECKPOINTS).
    asked = []

    class Recording:
        def checkpoint(self, model):
            return CHECKPOINTS.checkpoint(model)

        def variant(self, checkpoint):
            return "tactile_vision"

        def load(self, checkpoint, device, threads, sensors=None, *, calibrated=True):
            asked.append(calibrated)
            return CHECKPOINTS.load(checkpoint, device, None, sensors, calibrated=calibrated)

    sensors = portable("").sensor_models  # the default scenario's
    worker_state("evaluation").pop("scorers", None)  # scorers earlier tests loaded in this process
    for rule in ("calibrated", "raw"):
        _scorer(Scheme(str(run), probability=rule, loader=Recording()), sensors)
    assert asked == [True, False]
    # And the checkpoint loader gives the plain sigmoid a temperature of 1.
    path = CHECKPOINTS.checkpoint(str(run))
    assert CHECKPOINTS.load(path, "cpu", None, calibrated=False).temperature == 1.0
    assert CHECKPOINTS.load(path, "cpu", None).temperature == pytest.approx(temperature(read_meta(path), path))
    with pytest.raises(ValueError, match="--probability must be one of calibrated, raw"):
        Scheme(str(run), probability="softmax", loader=CHECKPOINTS)


def test_two_workers_give_the_same_trials_as_one(fast_scenario_yaml, tmp_path):
    from drake_grasp.selection.runner import EvaluationPlan, Scheme, evaluate, read_outcomes

    plan = EvaluationPlan(object_ids=(_rigid_object(),), trials_per_object=2, seed=6,
                          scenario_yaml=fast_scenario_yaml)
    evaluate(plan, Scheme("baseline"), tmp_path / "one", workers=1, progress=False, chunk=1)
    evaluate(plan, Scheme("baseline"), tmp_path / "two", workers=2, progress=False, chunk=1)
    one, two = read_outcomes(tmp_path / "one"), read_outcomes(tmp_path / "two")
    for a, b in zip(one, two, strict=True):
        for key in ("trial", "status", "success", "thetas", "lift_height_m", "placement", "sim_s"):
            assert a[key] == b[key], key


# ---- commands ---------------------------------------------------------------------------------

def _parser():
    from drake_grasp.commands import evaluate

    parser = argparse.ArgumentParser(prog="drake-grasp")
    evaluate.register(parser.add_subparsers(dest="command", required=True))
    return parser


def test_evaluate_command_prints_one_json_object(fast_scenario_file, tmp_path, capsys):
    args = _parser().parse_args(["evaluate", "--model", "baseline", "--objects", _rigid_object(),
                                 "--trials-per-object", "1", "--out", str(tmp_path / "out"), "--workers", "1",
                                 "--scenario", str(fast_scenario_file), "--json", "--no-progress", "--seed", "5"])
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mean_attempts"] == 1.0 and summary["per_object"][_rigid_object()]["trials"] == 1
    assert summary["wall_seconds"] > 0


def test_commands_reject_bad_input(tmp_path):
    parser = _parser()
    base = ["--objects", _rigid_object(), "--out", str(tmp_path)]
    args = parser.parse_args(["evaluate", "--model", str(tmp_path / "nothing"), *base])
    with pytest.raises(FileNotFoundError, match="checkpoint.safetensors"):
        args.func(args)
    args = parser.parse_args(["evaluate", "--model", "baseline", "--threshold", "2", *base])
    with pytest.raises(ValueError, match="threshold"):
        args.func(args)
    args = parser.parse_args(["table2", "--models", "baseline", "--proposers", "annealing", *base])
    with pytest.raises(ValueError, match="proposers"):
        args.func(args)
    args = parser.parse_args(["evaluate", "--model", "baseline", "--objects", "no-such-object", "--out", str(tmp_path)])
    with pytest.raises(ValueError):
        args.func(args)


def test_table2_markdown_and_pairing():
    from drake_grasp.selection.table2 import markdown, paired

    base = [{"object_id": "a", "trial": t, "success": s} for t, s in enumerate([1, 0, 0, 1])]
    model = [{"object_id": "a", "trial": t, "success": s} for t, s in enumerate([1, 1, 1, 0])]
    versus = paired(base, model)
    assert (versus["both"], versus["only_this"], versus["only_baseline"], versus["neither"]) == (1, 2, 1, 0)
    assert versus["mcnemar_p"] == pytest.approx(1.0)
    rows = [{"label": "Data collection", "per_object": {"a": 0.5}, "total_success": 0.5, "mean_attempts": 1.0,
             "median_attempts": 1.0, "max_attempts_used": 1, "status_counts": {"gave_up": 0}, "wall_seconds": 60,
             "vs_baseline": None},
            {"label": "Tactile + vision", "per_object": {"a": 0.75}, "total_success": 0.75, "mean_attempts": 2.5,
             "median_attempts": 2.0, "max_attempts_used": 6, "status_counts": {"gave_up": 1}, "wall_seconds": 120,
             "vs_baseline": versus}]
    text = markdown({"objects": ["a"], "plan": {"trials_per_object": 4}, "threshold": 0.9, "max_attempts": 50,
                     "rows": rows})
    assert "| Tactile + vision | 75% | **75%** |" in text and "2.50 / 2 / 6" in text and "1. a" in text
