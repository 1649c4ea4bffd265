"""Regrasp adjustments (drake_grasp/adjustments.py, issue 32): applied in the gripper frame
(hand-worked cases), and the choice of the best-rated adjustment on synthetic outcome models."""

import numpy as np
import pytest

from drake_grasp.adjustments import (
    AdjustmentRange,
    SearchSettings,
    apply_adjustment,
    best_of,
    cross_entropy_search,
    gripper_rotation,
    sample_adjustments,
)
from drake_grasp.motion import top_down_rotation


@pytest.mark.parametrize("phi", [0.0, 0.4, np.pi / 2, 2.9])
def test_the_gripper_frame_is_the_one_the_arm_is_driven_in(phi):
    np.testing.assert_allclose(gripper_rotation(phi), top_down_rotation(phi).matrix(), atol=1e-15)


def test_an_adjustment_moves_the_grasp_in_the_gripper_frame_by_hand():
    # phi = pi/2: the finger stroke x_G points along +y_W, across the jaws y_G along +x_W, z_G down.
    theta = np.array([0.50, 0.10, 0.05, np.pi / 2, 20.0])
    along_stroke = apply_adjustment(theta, [0.01, 0, 0, 0, 0])
    np.testing.assert_allclose(along_stroke, [0.50, 0.11, 0.05, np.pi / 2, 20.0], atol=1e-12)
    across_jaws = apply_adjustment(theta, [0, 0.01, 0, 0, 0])
    np.testing.assert_allclose(across_jaws, [0.51, 0.10, 0.05, np.pi / 2, 20.0], atol=1e-12)
    deeper = apply_adjustment(theta, [0, 0, 0.01, 0, 0])  # z_G is down: 1 cm nearer the table
    np.testing.assert_allclose(deeper, [0.50, 0.10, 0.04, np.pi / 2, 20.0], atol=1e-12)
    # phi = 0: the stroke is +x_W and across the jaws is -y_W.
    np.testing.assert_allclose(apply_adjustment([0.5, 0.1, 0.05, 0.0, 20.0], [0.0, 0.02, 0, 0, 5.0]),
                               [0.5, 0.08, 0.05, 0.0, 25.0], atol=1e-12)


def test_a_turn_is_about_the_downward_axis_and_keeps_phi_in_a_half_turn():
    theta = np.array([0.5, 0.1, 0.05, 0.1, 20.0])
    assert apply_adjustment(theta, [0, 0, 0, 0.05, 0])[3] == pytest.approx(0.05)  # about -z_W: phi falls
    assert apply_adjustment(theta, [0, 0, 0, 0.3, 0])[3] == pytest.approx(np.pi - 0.2)  # wrapped
    # No change is no change.
    np.testing.assert_array_equal(apply_adjustment(theta, np.zeros(5)), theta)
    with pytest.raises(ValueError, match="5 entries"):
        apply_adjustment(theta, [0.01, 0.0])


def test_sampled_adjustments_stay_in_range_and_include_no_change():
    span = AdjustmentRange()
    drawn = sample_adjustments(np.random.default_rng(3), 500, span)
    assert drawn.shape == (500, 5)
    np.testing.assert_array_equal(drawn[0], np.zeros(5))
    assert np.all(np.abs(drawn) <= span.half_widths())
    assert np.all(np.abs(drawn[1:]).max(axis=0) > 0.9 * span.half_widths())  # it spans the range
    np.testing.assert_array_equal(drawn, sample_adjustments(np.random.default_rng(3), 500, span))
    with pytest.raises(ValueError, match="non-negative"):
        AdjustmentRange(dx_m=-0.01)


def _peaked_model(target):
    """A synthetic outcome model: success most likely at `target`, falling off with distance scaled
    by the range (so every coordinate matters alike)."""
    half = AdjustmentRange().half_widths()

    def predict(adjustments):
        distance = np.linalg.norm((np.asarray(adjustments) - target) / half, axis=1)
        return np.exp(-2.0 * distance**2)
    return predict


def test_the_policy_picks_the_best_rated_of_its_candidates():
    target = np.array([0.004, -0.006, 0.002, 0.1, 3.0])
    candidates = sample_adjustments(np.random.default_rng(0), 32)
    chosen, p = best_of(_peaked_model(target), candidates)
    distances = np.linalg.norm((candidates - target) / AdjustmentRange().half_widths(), axis=1)
    np.testing.assert_array_equal(chosen, candidates[np.argmin(distances)])
    assert p == pytest.approx(np.exp(-2.0 * distances.min() ** 2))
    with pytest.raises(ValueError, match="probabilities for 32 candidates"):
        best_of(lambda a: np.ones(3), candidates)


def test_the_cross_entropy_search_gets_nearer_the_best_than_its_first_draw():
    target = np.array([0.004, -0.006, 0.002, 0.1, 3.0])
    predict = _peaked_model(target)
    settings = SearchSettings(samples=32, elite=6, iterations=4)
    first_draw_p = best_of(predict, sample_adjustments(np.random.default_rng(5), settings.samples))[1]
    chosen, p = cross_entropy_search(predict, np.random.default_rng(5), settings=settings)
    assert p == pytest.approx(float(predict(chosen[None])[0]))
    assert p > first_draw_p and p > 0.9
    assert np.all(np.abs(chosen) <= AdjustmentRange().half_widths())
    # One iteration is the uniform draw's best (the same generator gives the same draw).
    one = cross_entropy_search(predict, np.random.default_rng(5), settings=SearchSettings(32, 6, 1))
    assert one[1] == pytest.approx(first_draw_p)
