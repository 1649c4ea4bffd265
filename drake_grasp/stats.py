"""The statistics the study reports (docs/decisions.md, "Table 2 statistics and honest verdicts"):
binomial intervals, the paired tests, their power, and the rule that compares a difference of ours
with the paper's. Plain numbers (and numpy arrays) in, plain numbers out: no project imports.

- `wilson_interval`: Wilson's score interval for a success rate (Wilson 1927; Newcombe 1998,
  method 3), which stays inside [0, 1] and is not empty at 0 or n successes, unlike the normal one.
- `mcnemar_p`: the exact two-sided McNemar test, a sign test on the discordant pairs.
- `paired_difference_se`: the standard error of a difference of two paired success rates.
- `success_within`: the share of trials that succeeded using at most k closures, k = 1..cap.
- `pairs_needed`, `detectable_difference`: McNemar's sample size and power by Connor (1987).
- `compare_with_paper`: agrees / same direction, different size / disagrees.
- `bootstrap_accuracy`, `paired_comparison`: Table 1's accuracies and paired row comparisons,
  resampling whole test objects; `trials_needed`: the test trials a margin needs (issue 28).
"""

import dataclasses as dc
import math
from statistics import NormalDist

import numpy as np

ALPHA = 0.05  # two-sided significance level of every test and interval here
POWER = 0.8  # the power a comparison is sized for (issue 15)
Z = NormalDist().inv_cdf(1 - ALPHA / 2)  # 1.95996...


def wilson_interval(successes: int, trials: int, alpha: float = ALPHA) -> tuple:
    """(low, high) of the Wilson score interval of successes / trials at confidence 1 - alpha."""
    if trials <= 0 or not 0 <= successes <= trials:
        raise ValueError(f"wilson_interval: need 0 <= successes <= trials and trials > 0, got "
                         f"{successes} of {trials}")
    z = NormalDist().inv_cdf(1 - alpha / 2)
    p, n = successes / trials, trials
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # At 0 (or n) successes the bound is 0 (1) exactly; setting it removes the rounding.
    low = max(0.0, centre - half) if successes else 0.0
    high = min(1.0, centre + half) if successes < n else 1.0
    return low, high


def mcnemar_p(only_a: int, only_b: int) -> float:
    """Exact two-sided McNemar p: under no difference each discordant pair is a fair coin, so
    min(only_a, only_b) is Binomial(only_a + only_b, 1/2); twice its lower tail, at most 1."""
    if only_a < 0 or only_b < 0:
        raise ValueError(f"mcnemar_p: counts must be non-negative, got {only_a}, {only_b}")
    n, k = only_a + only_b, min(only_a, only_b)
    if n == 0:
        return 1.0
    return min(1.0, 2.0 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)


def paired_difference_se(only_a: int, only_b: int, pairs: int) -> float:
    """Standard error of rate(a) - rate(b) over `pairs` paired trials (a fraction):
    sqrt((p_ab + p_ba - (p_ab - p_ba)^2) / n), with p_ab the share a alone succeeded in."""
    if pairs <= 0 or only_a < 0 or only_b < 0 or only_a + only_b > pairs:
        raise ValueError(f"paired_difference_se: need 0 <= only_a + only_b <= pairs, got {only_a}, {only_b} "
                         f"of {pairs}")
    p_ab, p_ba = only_a / pairs, only_b / pairs
    return math.sqrt(max(0.0, p_ab + p_ba - (p_ab - p_ba) ** 2) / pairs)


def binomial_difference_se(p_a: float, p_b: float, trials: int) -> float:
    """Standard error of p_a - p_b for two independent samples of `trials` trials each."""
    return math.sqrt((p_a * (1 - p_a) + p_b * (1 - p_b)) / trials)


def success_within(attempts, successes, cap: int) -> list:
    """[share of trials that succeeded using at most k closures for k = 1..cap]. A trial's
    attempts count the lifted closure; a trial counts at k only if it succeeded by then, so the
    value at k is the same for any cap >= k (the proposals are paired draw by draw)."""
    attempts, successes = list(attempts), list(successes)
    if len(attempts) != len(successes) or not attempts:
        raise ValueError(f"success_within: need as many attempts as outcomes, at least one; got "
                         f"{len(attempts)} and {len(successes)}")
    if cap <= 0:
        raise ValueError(f"success_within: the cap must be positive, got {cap}")
    return [sum(1 for a, s in zip(attempts, successes) if s and a <= k) / len(attempts) for k in range(1, cap + 1)]


# ---- power (Connor 1987) -------------------------------------------------------------------
# Connor, R. J. (1987), "Sample size for testing differences in proportions for the paired-sample
# design", Biometrics 43(1):207-211: with discordance psi = p_ab + p_ba (the share of pairs in
# which exactly one scheme succeeds) and difference delta = p_ab - p_ba, McNemar's test at level
# alpha (two-sided) has power 1 - beta with
#     n = (z_{1-alpha/2} sqrt(psi) + z_{1-beta} sqrt(psi - delta^2))^2 / delta^2  pairs.
# A normal approximation: the exact test used on the data is a little more conservative.

def independent_discordance(p_a: float, p_b: float) -> float:
    """The discordance of two schemes whose outcomes are independent given their success rates:
    p_a (1 - p_b) + p_b (1 - p_a). Paired trials that share an object's placement are positively
    correlated in practice, which lowers the discordance and the pairs needed."""
    return p_a * (1 - p_b) + p_b * (1 - p_a)


def assumed_discordance(difference: float) -> float:
    """The assumption the study sizes with: independent outcomes at success rates 0.5 -+ d/2,
    i.e. 0.5 + d^2 / 2, the largest discordance of independent outcomes at difference d (so the
    most pairs needed)."""
    return independent_discordance(0.5 - difference / 2, 0.5 + difference / 2)


def pairs_needed(difference: float, discordance: float | None = None, alpha: float = ALPHA,
                 power: float = POWER) -> int:
    """Paired trials McNemar's test needs to detect `difference` (a fraction) at two-sided level
    `alpha` with `power` (Connor 1987), rounded up; discordance defaults to `assumed_discordance`."""
    delta = abs(difference)
    psi = assumed_discordance(delta) if discordance is None else discordance
    if not 0 < delta <= psi <= 1:
        raise ValueError(f"pairs_needed: need 0 < |difference| <= discordance <= 1, got {difference}, {psi}")
    if not 0 < alpha < 1 or not 0 < power < 1:
        raise ValueError(f"pairs_needed: alpha and power must be in (0, 1), got {alpha}, {power}")
    normal = NormalDist()
    root = normal.inv_cdf(1 - alpha / 2) * math.sqrt(psi) + normal.inv_cdf(power) * math.sqrt(psi - delta ** 2)
    return math.ceil(root ** 2 / delta ** 2 - 1e-9)  # 1e-9: a whole number computed as 23.000000001 stays 23


def detectable_difference(pairs: int, alpha: float = ALPHA, power: float = POWER) -> float | None:
    """The smallest difference (a fraction, to 0.001) that `pairs` paired trials detect at `alpha`
    with `power` under `assumed_discordance`; None when no difference up to 1 is detectable."""
    if pairs <= 0:
        raise ValueError(f"detectable_difference: pairs must be positive, got {pairs}")
    if pairs_needed(1.0, alpha=alpha, power=power) > pairs:
        return None
    low, high = 0.0, 1.0  # pairs_needed falls as the difference grows
    while high - low > 1e-7:
        middle = (low + high) / 2
        low, high = (middle, high) if pairs_needed(middle, alpha=alpha, power=power) > pairs else (low, middle)
    rounded = math.ceil(high * 1000 - 1e-6) / 1000
    return rounded if pairs_needed(rounded, alpha=alpha, power=power) <= pairs else round(rounded + 0.001, 3)


# ---- verdicts --------------------------------------------------------------------------------

AGREES, DIFFERENT_SIZE, DISAGREES = "agrees", "same direction, different size", "disagrees"
VERDICT_RULE = ("same sign as the paper's and within two combined standard errors of it: agrees; same sign "
                "but further: same direction, different size; otherwise: disagrees")


@dc.dataclass(frozen=True)
class Comparison:
    verdict: str  # AGREES | DIFFERENT_SIZE | DISAGREES
    gap: float  # |ours - paper|
    tolerance: float  # two combined standard errors
    paper_se_known: bool  # False: the tolerance is two of our standard errors alone


def compare_with_paper(ours: float, ours_se: float, paper: float, paper_se: float | None = None) -> Comparison:
    """Our difference against the paper's (any unit, the same for all four), by VERDICT_RULE. A
    zero difference has a sign of its own: it agrees only with a zero."""
    if ours_se < 0 or (paper_se is not None and paper_se < 0) or not all(
            math.isfinite(v) for v in (ours, ours_se, paper, paper_se or 0.0)):
        raise ValueError(f"compare_with_paper: need finite values and non-negative standard errors, got "
                         f"{ours}, {ours_se}, {paper}, {paper_se}")
    gap = abs(ours - paper)
    tolerance = 2 * math.hypot(ours_se, paper_se or 0.0)
    if (ours > 0) - (ours < 0) != (paper > 0) - (paper < 0):
        verdict = DISAGREES
    else:
        verdict = AGREES if gap <= tolerance else DIFFERENT_SIZE
    return Comparison(verdict, gap, tolerance, paper_se is not None)


# ---- Table 1: accuracies over objects, and paired comparisons (issue 28) ---------------------
# Table 1's test trials come in clusters: the grasps of one object share its shape, mass and
# friction, so they are not independent draws, and an interval that treats them as such is too
# narrow. Every interval and paired test below resamples whole objects (the cluster bootstrap,
# Davison & Hinkley 1997, section 3.8), and every comparison is paired on the same test trials:
# both rows' predictions of one grasp go into one resample together.

BOOTSTRAP_RESAMPLES = 2000  # percentile intervals at 95%: the 2.5% tails hold 50 resamples each
PAIRED_RULE = ("row A is above row B when the 95% interval of A - B, from a bootstrap over the test objects "
               "with both rows' predictions of each grasp paired, lies above zero; below when it lies below "
               "zero; otherwise this run cannot tell them apart")
ABOVE, BELOW, UNDECIDED = "above", "below", "cannot tell"


def _object_sums(values: dict, groups) -> tuple:
    """(the sorted group labels, {name: (groups,) per-group sums of values[name]}, (groups,) trial counts)."""
    labels, inverse = np.unique(np.asarray(groups), return_inverse=True)
    sums = {name: np.bincount(inverse, weights=np.asarray(v, float), minlength=len(labels))
            for name, v in values.items()}
    return labels, sums, np.bincount(inverse, minlength=len(labels)).astype(float)


def _resampled_weights(groups: int, resamples: int, seed: int) -> np.ndarray:
    """(resamples, groups) how often each group is drawn in each resample (groups drawn with replacement)."""
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, groups, size=(resamples, groups))
    return np.stack([np.bincount(row, minlength=groups) for row in draws]).astype(float)


def _check_trials(*arrays) -> None:
    lengths = {len(a) for a in arrays}
    if len(lengths) != 1 or 0 in lengths:
        raise ValueError(f"need the same, non-zero number of trials in each array, got {sorted(lengths)}")


def bootstrap_accuracy(correct, groups, *, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0,
                       alpha: float = ALPHA) -> dict:
    """{"accuracy", "interval": (low, high), "objects", "trials"}: the share of `correct` (0/1 per
    test trial) and its percentile interval at 1 - alpha from `resamples` resamples of whole
    groups (objects), each resample's accuracy its correct trials over its trials."""
    correct = np.asarray(correct, float)
    _check_trials(correct, groups)
    _, sums, counts = _object_sums({"correct": correct}, groups)
    weights = _resampled_weights(len(counts), resamples, seed)
    accuracy = weights @ sums["correct"] / (weights @ counts)
    low, high = np.quantile(accuracy, [alpha / 2, 1 - alpha / 2])
    return {"accuracy": float(correct.mean()), "interval": (float(low), float(high)), "objects": len(counts),
            "trials": len(correct)}


def paired_comparison(correct_a, correct_b, groups, *, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0,
                      alpha: float = ALPHA) -> dict:
    """Row A against row B on the same test trials (0/1 correct per trial, in the same order):
    "difference" (accuracy A - B), its percentile "interval" from the object bootstrap, the
    bootstrap's two-sided "p" (twice the smaller share of resamples on either side of zero, at
    least 1 / resamples), McNemar's exact p over the trials as if independent ("mcnemar_p", for
    reference: it ignores the objects), the discordant counts, and the "verdict" by PAIRED_RULE."""
    a, b = np.asarray(correct_a, float), np.asarray(correct_b, float)
    _check_trials(a, b, groups)
    _, sums, counts = _object_sums({"difference": a - b}, groups)
    weights = _resampled_weights(len(counts), resamples, seed)
    differences = weights @ sums["difference"] / (weights @ counts)
    low, high = np.quantile(differences, [alpha / 2, 1 - alpha / 2])
    tail = min(np.mean(differences <= 0), np.mean(differences >= 0))
    only_a, only_b = int(np.sum((a == 1) & (b == 0))), int(np.sum((a == 0) & (b == 1)))
    verdict = ABOVE if low > 0 else BELOW if high < 0 else UNDECIDED
    return {"difference": float(a.mean() - b.mean()), "interval": (float(low), float(high)),
            "se": float(differences.std(ddof=1)), "p": float(max(min(1.0, 2 * tail), 1 / resamples)),
            "only_a": only_a, "only_b": only_b, "mcnemar_p": mcnemar_p(only_a, only_b), "verdict": verdict,
            "objects": len(counts), "trials": len(a)}


def trials_needed(margin: float, se: float, trials: int, *, alpha: float = ALPHA, power: float = POWER) -> int | None:
    """Test trials at which a true difference `margin` (a fraction) is detected at two-sided level
    `alpha` with `power`, given that `trials` trials measured its standard error as `se`: the
    normal approximation n = trials (z_{1-alpha/2} + z_power)^2 se^2 / margin^2, assuming the
    standard error falls as one over the root of the trials (more grasps of the same kind of
    objects). None for a margin of zero or less: no number of trials detects a difference that
    is not there."""
    if trials <= 0 or se < 0 or not all(math.isfinite(v) for v in (margin, se)):
        raise ValueError(f"trials_needed: need trials > 0 and finite margin and se >= 0, got {margin}, {se}, {trials}")
    if margin <= 0:
        return None
    normal = NormalDist()
    z = normal.inv_cdf(1 - alpha / 2) + normal.inv_cdf(power)
    return max(1, math.ceil(trials * (z * se / margin) ** 2 - 1e-9))
