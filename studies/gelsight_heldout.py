"""The held-out rules a calibrated GelSight must meet (issue 30), and the leave-presses-out
cross-validation that keeps them from resting on one split.

Each rule compares the calibrated sensor with the real presses it did not see (and the first
with the hand-set sensor on the same presses, press by press):
  - RMSE of the difference image below the hand-set sensor's: the paired mean difference
    (calibrated - hand-set, per press) has its 95% t-interval wholly below zero;
  - edge rise (median over the presses) within EDGE_RISE_TOLERANCE of the real median;
  - clipped share of the contact pixels (mean over the presses) within CLIPPED_SHARE_POINTS of
    the real mean;
  - colour order (R, G, B maxima around the imprint) the real one's, in every split.
The cross-validation splits the presses into `folds` groups (press i in group i mod folds, so
group folds - 1 is the calibration's own held-out set), fits the optics without each group, and
pools the per-press measures of every group under the fit that did not see it: every press is
held out once. The spread of the folds' fitted optics gives each parameter's delete-a-group
jackknife standard error.
"""

import numpy as np
from scipy import stats

from drake_grasp.gelsight import calibration as cal
from drake_grasp.gelsight.calibration_fit import field_values

EDGE_RISE_TOLERANCE = 0.10  # |simulated - real| / real of the median edge rise (issue 30)
CLIPPED_SHARE_POINTS = 3.0  # |simulated - real| of the mean clipped share, percentage points (issue 30)
SENSOR, BASELINE = "calibrated", "hand-set"


def _orders(value) -> list:
    return [value] if isinstance(value, str) else list(value)


def verdicts(results: dict) -> list:
    """[{measure, rule, real, calibrated, hand-set, holds}] for compare()'s (or pool()'s) results."""
    real, sensor, baseline = results["real"], results["sensors"][SENSOR], results["sensors"][BASELINE]
    diff = np.asarray(sensor["rmse_dn"]) - np.asarray(baseline["rmse_dn"])
    half = stats.t.ppf(0.975, len(diff) - 1) * diff.std(ddof=1) / np.sqrt(len(diff)) if len(diff) > 1 else np.inf
    rise = {name: float(np.nanmedian(r["edge_rise_mm"])) for name, r in (("real", real), (SENSOR, sensor),
                                                                        (BASELINE, baseline))}
    clipped = {name: 100 * float(np.mean(r["clipped_share"])) for name, r in (("real", real), (SENSOR, sensor),
                                                                             (BASELINE, baseline))}
    real_orders, sensor_orders, baseline_orders = (_orders(r["colour_order"]) for r in (real, sensor, baseline))
    right = sum(a == b for a, b in zip(sensor_orders, real_orders))
    return [
        {"measure": "RMSE of the difference, DN (mean)",
         "rule": f"calibrated - hand-set per press, 95% interval below 0 ({diff.mean():+.1f} +- {half:.1f})",
         "real": "-", SENSOR: f"{np.mean(sensor['rmse_dn']):.1f}", BASELINE: f"{np.mean(baseline['rmse_dn']):.1f}",
         "holds": bool(diff.mean() + half < 0)},
        {"measure": "edge rise, mm (median)",
         "rule": f"within {100 * EDGE_RISE_TOLERANCE:.0f}% of the real "
                 f"({100 * (rise[SENSOR] / rise['real'] - 1):+.1f}%)",
         "real": f"{rise['real']:.2f}", SENSOR: f"{rise[SENSOR]:.2f}", BASELINE: f"{rise[BASELINE]:.2f}",
         "holds": bool(abs(rise[SENSOR] / rise["real"] - 1) <= EDGE_RISE_TOLERANCE)},
        {"measure": "contact pixels clipped, % (mean)",
         "rule": f"within {CLIPPED_SHARE_POINTS:.0f} points of the real ({clipped[SENSOR] - clipped['real']:+.1f})",
         "real": f"{clipped['real']:.1f}", SENSOR: f"{clipped[SENSOR]:.1f}", BASELINE: f"{clipped[BASELINE]:.1f}",
         "holds": bool(abs(clipped[SENSOR] - clipped["real"]) <= CLIPPED_SHARE_POINTS)},
        {"measure": "R, G, B order around the imprint",
         "rule": f"the real order in every split ({right} of {len(real_orders)})",
         "real": ", ".join(sorted(set(real_orders))), SENSOR: ", ".join(sorted(set(sensor_orders))),
         BASELINE: ", ".join(sorted(set(baseline_orders))), "holds": right == len(real_orders)},
    ]


def verdict_lines(rows: list, title: str) -> list:
    lines = [title, "", f"| measure | real | {SENSOR} | {BASELINE} | rule (measured) | holds |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['measure']} | {r['real']} | {r[SENSOR]} | {r[BASELINE]} | {r['rule']} | "
              f"{'yes' if r['holds'] else 'no'} |" for r in rows]
    return lines


def fold_held_out(count: int, folds: int, fold: int) -> list:
    """The presses group `fold` holds out: press i belongs to group i mod folds."""
    return [i for i in range(count) if i % folds == fold]


def pool(fold_results: list) -> dict:
    """compare()'s results of every fold, per-press lists joined and colour orders listed per fold."""
    def joined(parts, key):
        return [value for part in parts for value in part[key]]

    real = [r["real"] for r in fold_results]
    pooled = {"held_out": joined(fold_results, "held_out"),
              "real": {"edge_rise_mm": joined(real, "edge_rise_mm"), "clipped_share": joined(real, "clipped_share"),
                       "colour_order": [r["colour_order"] for r in real]}, "sensors": {}}
    for name in fold_results[0]["sensors"]:
        parts = [r["sensors"][name] for r in fold_results]
        pooled["sensors"][name] = {key: joined(parts, key) for key in ("rmse_dn", "edge_rise_mm", "clipped_share")}
        pooled["sensors"][name]["colour_order"] = [part["colour_order"] for part in parts]
    return pooled


def jackknife_errors(fold_optics: list) -> dict:
    """{field: delete-a-group jackknife standard error} over the folds' fitted optics:
    sqrt((k - 1) / k sum (theta_i - mean theta)^2)."""
    values = np.array([list(field_values(o).values()) for o in fold_optics])
    k = len(values)
    spread = np.sqrt((k - 1) / k * np.sum((values - values.mean(axis=0)) ** 2, axis=0))
    return dict(zip(field_values(fold_optics[0]), spread.tolist()))


def cross_validate(presses, compare, *, folds: int, ball_radius_m: float, mm_per_px: float, restarts: int,
                   baseline, progress=print) -> dict:
    """{"folds": [{held_out, converged, evaluations, cost}], "pooled": pool(...), "jackknife": {...}}:
    the optics fitted without each group, measured on that group (compare: the study's)."""
    if folds < 2:
        raise ValueError(f"a cross-validation needs at least 2 folds, got {folds}")
    count = len(presses.images)
    fold_results, fold_optics, summary = [], [], []
    for fold in range(folds):
        held = fold_held_out(count, folds, fold)
        progress(f"fold {fold + 1} of {folds}: holding out {held}")
        fitted = cal.calibrate(presses, ball_radius_m=ball_radius_m, mm_per_px=mm_per_px, held_out=held,
                               restarts=restarts, progress=lambda message: None)
        fold_optics.append(fitted.optics)
        chosen = fitted.chosen
        summary.append({"held_out": held, "converged": chosen.converged, "evaluations": chosen.evaluations,
                        "cost": chosen.cost, "start": chosen.start})
        results, _, _ = compare(presses, {SENSOR: fitted.optics, BASELINE: baseline}, ball_radius_m=ball_radius_m,
                                mm_per_px=mm_per_px, held_out=held)
        fold_results.append(results)
    return {"folds": summary, "pooled": pool(fold_results), "jackknife": jackknife_errors(fold_optics)}
