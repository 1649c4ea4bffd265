"""The held-out rules of a calibrated GelSight (studies/gelsight_heldout.py) on hand-worked
results, and the cross-validation's groups and jackknife."""

import dataclasses

import numpy as np
import pytest

from drake_grasp.gelsight.calibration_fit import field_values
from drake_grasp.gelsight.optics import OpticsConfig
from studies import gelsight_heldout as heldout


def _results(sensor_rmse, baseline_rmse, rise, clipped, order="counter-clockwise"):
    """compare()-shaped results: the real presses have edge rise 2.0 mm and 10% clipped."""
    n = len(sensor_rmse)
    return {"held_out": list(range(n)),
            "real": {"edge_rise_mm": [2.0] * n, "clipped_share": [0.10] * n, "colour_order": "counter-clockwise"},
            "sensors": {"calibrated": {"rmse_dn": sensor_rmse, "edge_rise_mm": [rise] * n,
                                       "clipped_share": [clipped] * n, "colour_order": order},
                        "hand-set": {"rmse_dn": baseline_rmse, "edge_rise_mm": [0.9] * n,
                                     "clipped_share": [0.04] * n, "colour_order": "clockwise"}}}


def _holds(results):
    return [row["holds"] for row in heldout.verdicts(results)]


def test_every_rule_holds_just_inside_its_bound_and_fails_just_past_it():
    assert _holds(_results([8.0, 9.0, 10.0], [30.0, 29.0, 31.0], rise=1.81, clipped=0.129)) == [True] * 4
    # The edge rise 9.5% short passes; 11% short does not. Clipping 2.9 points off passes; 3.5 does not.
    assert _holds(_results([8.0, 9.0, 10.0], [30.0, 29.0, 31.0], rise=1.78, clipped=0.135)) == [True, False, False,
                                                                                                  True]
    assert _holds(_results([8.0, 9.0, 10.0], [30.0, 29.0, 31.0], rise=2.19, clipped=0.071, order="clockwise")) == [
        True, True, True, False]


def test_the_rmse_rule_needs_the_paired_interval_below_zero_not_a_lower_mean():
    # Lower on average (-1 DN) but the presses disagree: the 95% interval straddles zero.
    rows = heldout.verdicts(_results([5.0, 25.0, 6.0], [10.0, 20.0, 9.0], rise=2.0, clipped=0.10))
    assert rows[0]["holds"] is False and "-1.0 +-" in rows[0]["rule"]
    rows = heldout.verdicts(_results([9.0, 9.5, 10.0], [10.0, 10.4, 11.1], rise=2.0, clipped=0.10))
    assert rows[0]["holds"] is True


def test_pooled_folds_hold_the_colour_rule_only_when_every_fold_has_the_real_order():
    folds = [_results([8.0, 9.0], [30.0, 31.0], rise=2.0, clipped=0.1),
             _results([8.5, 9.5], [30.0, 32.0], rise=2.0, clipped=0.1, order="clockwise")]
    pooled = heldout.pool(folds)
    assert pooled["sensors"]["calibrated"]["rmse_dn"] == [8.0, 9.0, 8.5, 9.5]
    rows = heldout.verdicts(pooled)
    assert rows[3]["holds"] is False and "(1 of 2)" in rows[3]["rule"]
    assert all(row["holds"] for row in rows[:3])


def test_every_press_is_held_out_exactly_once_and_the_last_group_is_the_calibrations_own():
    from drake_grasp.gelsight.calibration import split_presses

    groups = [heldout.fold_held_out(49, 5, k) for k in range(5)]
    assert sorted(i for g in groups for i in g) == list(range(49))
    assert groups[4] == split_presses(49, 5)[1]
    with pytest.raises(ValueError, match="at least 2 folds"):
        heldout.cross_validate(None, None, folds=1, ball_radius_m=0.002, mm_per_px=0.1, restarts=1, baseline=None)


def test_the_jackknife_is_the_spread_of_the_folds_scaled_by_k_minus_one():
    base = OpticsConfig()
    folds = [dataclasses.replace(base, vignetting=v) for v in (0.2, 0.3, 0.4, 0.5)]
    errors = heldout.jackknife_errors(folds)
    # sqrt(3/4 * (0.15^2 + 0.05^2 + 0.05^2 + 0.15^2)) = sqrt(0.0375)
    assert np.isclose(errors["vignetting"], np.sqrt(0.0375))
    assert errors["response_exponent"] == 0.0 and set(errors) == set(field_values(base))
