"""Calibrated success probabilities (issue 15): temperature scaling, and how calibration is measured.

The closed loop lifts a grasp when the network's success probability reaches 0.9
(drake_grasp/plans.py DEFAULT_THRESHOLD): that is a promise of 90% success only if the network's
probabilities are frequencies. Networks trained with cross-entropy are not, as a rule: they are
overconfident once they fit their training set (Guo et al. 2017, "On Calibration of Modern Neural
Networks", ICML). The remedy there, and here, is *temperature scaling*: one scalar T > 0, fitted
by minimising the negative log-likelihood of held-out logits, turns a logit z into the probability
sigmoid(z / T). It changes no prediction's side of 0.5 (so no accuracy), only how sure it is.

- `fit_temperature`: T from held-out logits and labels; `calibrate`: the T training keeps
  (training/train.py fits it on training objects held out of the fit, docs/decisions.md
  "Calibrated probabilities (issue 15)"), T = 1 where the held-out trials cannot tell it.
- `probabilities`: sigmoid(z / T), the one place a logit becomes a probability (Table 1's
  evaluation, the scorer in the loop).
- `calibration_error`: the expected calibration error over ECE_BINS equal-width bins.
- `reliability`: those bins' counts, mean probability and success rate (the reliability diagram).
- `confident`: how often p >= a threshold, and the success rate (precision) of those grasps.
"""

import math

import numpy as np

# Guo et al. 2017 compute the ECE over M = 15 equal-width bins of the confidence; so do we, of the
# success probability (a binary output: the bins of p, not of max(p, 1 - p)).
ECE_BINS = 15
# The fitted temperature is kept in [T_MIN, T_MAX]. The NLL keeps falling towards T -> 0 when the
# held-out logits are separated without error (a few objects can be), and towards T -> infinity
# when their sign is no better than chance; either end is a statement about too small a held-out
# set, not a calibration. At T = 20 a logit of 10 gives p = 0.62, at T = 0.05 a logit of 0.15
# gives p = 0.95: beyond these the probabilities are all 0.5 or all 0 / 1.
T_MIN, T_MAX = 0.05, 20.0
METHODS = ("temperature", "none")  # config train.calibration


def probabilities(logits, temperature: float = 1.0) -> np.ndarray:
    """sigmoid(logits / temperature), float64, without overflow for large |logit|."""
    if not (temperature > 0 and math.isfinite(temperature)):
        raise ValueError(f"temperature must be positive and finite, got {temperature}")
    z = np.asarray(logits, np.float64) / temperature
    return np.exp(-np.logaddexp(0.0, -z))  # 1 / (1 + e^-z)


def nll(logits, labels, temperature: float = 1.0) -> float:
    """Mean binary negative log-likelihood of `labels` (1 success, 0 failure) under sigmoid(z / T)."""
    z = np.asarray(logits, np.float64) / temperature
    sign = 2.0 * (np.asarray(labels) >= 0.5) - 1.0
    return float(np.mean(np.logaddexp(0.0, -sign * z))) if len(z) else float("nan")


def fit_temperature(logits, labels) -> dict:
    """The temperature minimising the held-out NLL (Guo et al. 2017, section 4.2).

    The NLL is convex in beta = 1/T (a softplus of a linear function of beta, summed), so its
    derivative grows with beta and the minimum is where it crosses zero: found by bisection in
    log beta over [1/T_MAX, 1/T_MIN] to a relative 1e-9. Returns {"temperature", "trials",
    "nll_before" (T = 1), "nll_after", "at_bound" (the minimum lies at or beyond a bound, T
    clipped to it)}. ValueError without logits or with only one class among the labels (then no
    temperature is told by the data: every logit pushed far enough out fits them)."""
    z = np.asarray(logits, np.float64)
    y = np.asarray(labels) >= 0.5
    if z.shape != y.shape or z.ndim != 1:
        raise ValueError(f"logits and labels must be 1-D arrays of one length, got {z.shape} and {y.shape}")
    if not len(z) or y.all() or not y.any():
        raise ValueError(f"a temperature needs held-out trials of both outcomes, got {int(y.sum())} successes "
                         f"and {int((~y).sum())} failures")
    if not np.isfinite(z).all():
        raise ValueError("the logits to calibrate hold non-finite values")
    sz = np.where(y, 1.0, -1.0) * z

    def slope(log_beta: float) -> float:  # d NLL / d beta, up to the positive factor 1/n
        return float(np.sum(-sz * probabilities(-np.exp(log_beta) * sz)))

    low, high = math.log(1 / T_MAX), math.log(1 / T_MIN)
    at_bound = True
    if slope(low) >= 0:
        temperature = T_MAX
    elif slope(high) <= 0:
        temperature = T_MIN
    else:
        at_bound = False
        while high - low > 1e-9:
            middle = 0.5 * (low + high)
            low, high = (middle, high) if slope(middle) < 0 else (low, middle)
        temperature = float(np.exp(-0.5 * (low + high)))
    return {"temperature": temperature, "trials": int(len(z)), "nll_before": nll(z, y),
            "nll_after": nll(z, y, temperature), "at_bound": at_bound}


def calibrate(logits, labels) -> dict:
    """The temperature training uses: `fit_temperature`'s, except where the held-out trials
    cannot tell it. Then T = 1 (the plain sigmoid) and "note" says why: the trials are all of
    one outcome, or their NLL keeps falling towards T_MIN (they are separated without error,
    which a few objects can be by luck; sharpening every probability to 0 or 1 on that evidence
    would make the loop lift anything the network leans towards). A fit at T_MAX is kept: the
    held-out logits are no better than chance, and flat probabilities that never reach the lift
    threshold are what such a network should give. Returns fit_temperature's record (without
    its fields when nothing was fitted) with "temperature" and, if it fell back, "note" (and
    "fitted_temperature", "nll_at_fitted": where the fit stopped; "nll_after" is then T = 1's)."""
    try:
        fitted = fit_temperature(logits, labels)
    except ValueError as error:
        return {"temperature": 1.0, "note": f"not calibrated, T = 1: {error}"}
    if fitted["temperature"] == T_MIN:
        return {**fitted, "fitted_temperature": fitted["temperature"], "nll_at_fitted": fitted["nll_after"],
                "temperature": 1.0, "nll_after": fitted["nll_before"],
                "note": f"not calibrated, T = 1: the {fitted['trials']} held-out trials are separated without "
                        f"error, so their likelihood grows without bound as T falls (fit stopped at T = {T_MIN})"}
    if fitted["at_bound"]:
        fitted["note"] = (f"T = {T_MAX}, the upper bound: the held-out logits are no better than chance, "
                          f"so the probabilities are flattened towards 0.5")
    return fitted


def calibration_record(logits, labels) -> dict:
    """`calibrate`'s record for held-out `logits` and `labels`, with their calibration error
    before (the plain sigmoid) and after (sigmoid(logit / T))."""
    logits, labels = np.asarray(logits), np.asarray(labels)
    fitted = calibrate(logits, labels)
    fitted["calibration_error_before"] = calibration_error(probabilities(logits), labels)
    fitted["calibration_error_after"] = calibration_error(probabilities(logits, fitted["temperature"]), labels)
    return fitted


def _bins(probs: np.ndarray, bins: int) -> np.ndarray:
    return np.minimum((probs * bins).astype(int), bins - 1)  # probability 1.0 falls in the last bin


def calibration_error(probs, labels, bins: int = ECE_BINS) -> float:
    """Expected calibration error: over `bins` equal-width bins of the predicted success
    probability, the trial-weighted mean |success rate - mean probability|. 0 for a model whose
    0.9s succeed 90% of the time; what matters when a threshold such as 0.9 gates a lift."""
    if not len(labels):
        return float("nan")
    probs, outcomes = np.asarray(probs, float), (np.asarray(labels) >= 0.5).astype(float)
    which = _bins(probs, bins)
    gap = 0.0
    for b in np.unique(which):
        members = which == b
        gap += members.sum() * abs(outcomes[members].mean() - probs[members].mean())
    return float(gap / len(labels))


def reliability(probs, labels, bins: int = ECE_BINS) -> dict:
    """Per equal-width bin of p: {"edges" (bins + 1), "counts", "mean_probability", "success_rate"}
    (None in the last two where a bin is empty): a reliability diagram's data."""
    probs, outcomes = np.asarray(probs, float), (np.asarray(labels) >= 0.5).astype(float)
    which = _bins(probs, bins)
    counts, means, rates = [], [], []
    for b in range(bins):
        members = which == b
        counts.append(int(members.sum()))
        means.append(float(probs[members].mean()) if members.any() else None)
        rates.append(float(outcomes[members].mean()) if members.any() else None)
    return {"edges": np.linspace(0, 1, bins + 1).tolist(), "counts": counts, "mean_probability": means,
            "success_rate": rates}


def confident(probs, labels, threshold: float) -> dict:
    """How often p >= threshold (the loop's lift) and how often those grasps succeeded:
    {"threshold", "trials", "count", "share", "successes", "precision" (None when no p reached it)}."""
    probs, outcomes = np.asarray(probs, float), np.asarray(labels) >= 0.5
    lifted = probs >= threshold
    count, successes = int(lifted.sum()), int(outcomes[lifted].sum())
    return {"threshold": threshold, "trials": int(len(probs)), "count": count,
            "share": count / len(probs) if len(probs) else None, "successes": successes,
            "precision": successes / count if count else None}


def pooled_confident(records) -> dict:
    """`confident` records of several test sets (Table 1's splits) as one: counts added."""
    records = list(records)
    trials = sum(r["trials"] for r in records)
    count = sum(r["count"] for r in records)
    successes = sum(r["successes"] for r in records)
    return {"threshold": records[0]["threshold"] if records else None, "trials": trials, "count": count,
            "share": count / trials if trials else None, "successes": successes,
            "precision": successes / count if count else None}
