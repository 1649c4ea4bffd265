"""drake_grasp/stats.py and Table 2's statistics (docs/decisions.md, "Table 2 statistics and honest
verdicts"): numbers worked by hand or taken from the literature, not from the code."""

import json
import math

import numpy as np
import pytest

from drake_grasp import stats
from drake_grasp.selection import table2
from drake_grasp.stats import ABOVE, BELOW, UNDECIDED, bootstrap_accuracy, mcnemar_p, paired_comparison, trials_needed


def test_wilson_interval_by_hand_and_against_newcombe():
    # 14 of 24, z = 1.959964 (z^2 = 3.841459): centre (14/24 + z^2/48) / (1 + z^2/24)
    # = (0.583333 + 0.080030) / 1.160061 = 0.571834; half-width
    # z sqrt(0.583333 * 0.416667 / 24 + z^2 / 2304) / 1.160061 = 1.959964 * 0.108605 / 1.160061 = 0.183494.
    low, high = stats.wilson_interval(14, 24)
    assert (low, high) == (pytest.approx(0.388340, abs=1e-5), pytest.approx(0.755328, abs=1e-5))
    # Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (Wilson score, no correction).
    assert stats.wilson_interval(81, 263) == (pytest.approx(0.2553, abs=5e-5), pytest.approx(0.3662, abs=5e-5))
    assert stats.wilson_interval(15, 148) == (pytest.approx(0.0624, abs=5e-5), pytest.approx(0.1605, abs=5e-5))
    # 0 of 10: exactly 0 below, z^2 / (n + z^2) = 3.841459 / 13.841459 above.
    assert stats.wilson_interval(0, 10) == (0.0, pytest.approx(0.277533, abs=1e-6))
    assert stats.wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(ValueError, match="successes"):
        stats.wilson_interval(3, 2)


def test_mcnemar_exact_p_on_small_tables():
    # 3 discordant pairs all one way: 2 * P(X <= 0), X ~ Binomial(3, 1/2) = 2 / 8.
    assert stats.mcnemar_p(3, 0) == 0.25 == stats.mcnemar_p(0, 3)
    # 5 vs 1: 2 * (1 + 6) / 64.
    assert stats.mcnemar_p(5, 1) == pytest.approx(14 / 64)
    # Armitage and Berry (1994, p. 127), two culture media: 12 and 2 discordant specimens; the exact
    # two-sided P is 0.0129 (StatsDirect's matched-pairs example): 2 * (1 + 14 + 91) / 2^14.
    assert stats.mcnemar_p(12, 2) == pytest.approx(212 / 16384) and round(stats.mcnemar_p(12, 2), 4) == 0.0129
    assert stats.mcnemar_p(2, 2) == 1.0 and stats.mcnemar_p(0, 0) == 1.0


def test_paired_difference_standard_error_by_hand():
    # 24 pairs, a alone 6, b alone 2: (6/24 + 2/24 - (4/24)^2) / 24 = (0.333333 - 0.027778) / 24.
    assert stats.paired_difference_se(6, 2, 24) == pytest.approx(math.sqrt(0.305556 / 24), abs=1e-6)
    assert stats.paired_difference_se(0, 0, 24) == 0.0
    with pytest.raises(ValueError):
        stats.paired_difference_se(20, 10, 24)


def test_success_within_k_counts_trials_that_succeeded_by_k():
    attempts, successes = [1, 3, 2, 5, 4], [True, True, False, True, False]
    # k = 1: the first trial; k = 3: and the second; k = 5: and the fourth; failures never count.
    assert stats.success_within(attempts, successes, 5) == [0.2, 0.2, 0.4, 0.4, 0.6]
    assert stats.success_within(attempts, successes, 3) == stats.success_within(attempts, successes, 7)[:3]
    with pytest.raises(ValueError):
        stats.success_within([1], [True, False], 3)


def test_mcnemar_sample_size_matches_connor_1987():
    # Connor (1987, p. 209) as worked at powerandsamplesize.com (McNemar Z-test, 2-sided):
    # p01 = 0.45, p10 = 0.05, alpha 0.05, 80% power -> 23 pairs.
    assert stats.pairs_needed(0.05 - 0.45, discordance=0.5) == 23
    # The study's assumption at 15 points: psi = 0.5 + 0.15^2 / 2 = 0.51125, so
    # n = (1.959964 sqrt(0.51125) + 0.841621 sqrt(0.48875))^2 / 0.0225 = (1.401410 + 0.588388)^2 / 0.0225 = 175.97.
    assert stats.assumed_discordance(0.15) == pytest.approx(0.51125)
    assert stats.pairs_needed(0.15) == 176
    detectable = stats.detectable_difference(24)
    assert stats.pairs_needed(detectable) <= 24 < stats.pairs_needed(detectable - 0.001)
    assert detectable == pytest.approx(0.417, abs=1e-3)
    assert stats.detectable_difference(176) == 0.15
    assert stats.detectable_difference(2) is None  # even a 100-point difference needs 4 pairs
    with pytest.raises(ValueError, match="discordance"):
        stats.pairs_needed(0.3, discordance=0.2)


@pytest.mark.parametrize("ours, ours_se, paper, paper_se, verdict", [
    (36.0, 5.5, 9.0, None, stats.DIFFERENT_SIZE),  # Table 1's touch advantage: 27 points apart, tolerance 11
    (36.0, 5.5, 9.0, math.hypot(0.3, 1.0), stats.DIFFERENT_SIZE),
    (12.0, 2.0, 9.0, 1.0, stats.AGREES),  # 3 apart, tolerance 2 * sqrt(5) = 4.47
    (14.0, 2.0, 9.0, 1.0, stats.DIFFERENT_SIZE),  # 5 apart
    (-58.0, 10.0, 37.0, 5.6, stats.DISAGREES),
    (-1.0, 20.0, 9.0, 1.0, stats.DISAGREES),  # within the tolerance, but the other sign
    (0.0, 14.0, 51.0, 5.0, stats.DISAGREES),
])
def test_the_verdict_rule_on_hand_made_cases(ours, ours_se, paper, paper_se, verdict):
    comparison = stats.compare_with_paper(ours, ours_se, paper, paper_se)
    assert comparison.verdict == verdict
    assert comparison.paper_se_known == (paper_se is not None)
    assert comparison.gap == pytest.approx(abs(ours - paper))


def test_the_verdict_uses_our_standard_error_alone_when_the_papers_is_unknown():
    assert stats.compare_with_paper(36.0, 5.5, 9.0).tolerance == pytest.approx(11.0)
    assert stats.compare_with_paper(36.0, 5.5, 9.0, 4.4).tolerance == pytest.approx(2 * math.hypot(5.5, 4.4))
    with pytest.raises(ValueError, match="standard errors"):
        stats.compare_with_paper(1.0, -1.0, 2.0)


def _trials(successes, attempts, statuses=None):
    statuses = statuses or ["lifted" if s else "gave_up" for s in successes]
    return [{"object_id": "a" if t % 2 == 0 else "b", "trial": t // 2, "success": bool(s), "attempts": k,
             "status": st} for t, (s, k, st) in enumerate(zip(successes, attempts, statuses))]


# Six paired trials of three schemes, cap 3.
BASE = _trials([1, 0, 1, 0, 0, 1], [1] * 6, ["lifted"] * 6)
VISION = _trials([0, 0, 0, 0, 0, 0], [3] * 6)
TOUCH = _trials([1, 1, 0, 1, 1, 1], [1, 2, 3, 3, 3, 2], ["lifted", "lifted", "lifted", "lifted", "lifted", "lifted"])
# TOUCH's third trial was lifted and dropped: 5 of its 6 lifted grasps held.


def test_table2_statistics_on_a_hand_worked_example():
    result = table2.statistics({"baseline": BASE, "vision": VISION, "tactile_vision": TOUCH}, max_attempts=3)
    touch = result["schemes"]["tactile_vision"]
    assert (touch["successes"], touch["trials"], touch["lifted"], touch["lifted_held"]) == (5, 6, 6, 5)
    assert touch["precision"] == pytest.approx(5 / 6)
    assert touch["mean_closures"] == pytest.approx(14 / 6)
    assert touch["success_within_k"] == pytest.approx([1 / 6, 3 / 6, 5 / 6])
    assert touch["wilson_95"] == pytest.approx(list(stats.wilson_interval(5, 6)))
    vision = result["schemes"]["vision"]
    assert vision["lifted"] == 0 and vision["precision"] is None and vision["success_within_k"] == [0, 0, 0]
    pairs = {(p["a"], p["b"]): p for p in result["pairs"]}
    assert list(pairs) == [("vision", "baseline"), ("tactile_vision", "baseline"), ("tactile_vision", "vision")]
    # touch against the baseline: both in trials 0 and 5, touch alone in 1, 3, 4, the baseline alone in 2.
    versus = pairs[("tactile_vision", "baseline")]
    assert (versus["both"], versus["only_a"], versus["only_b"], versus["neither"]) == (2, 3, 1, 0)
    assert versus["difference"] == pytest.approx(2 / 6)
    assert versus["mcnemar_p"] == pytest.approx(stats.mcnemar_p(3, 1)) == pytest.approx(10 / 16)
    assert pairs[("tactile_vision", "vision")]["mcnemar_p"] == pytest.approx(2 / 32)  # 5 vs 0


def test_table2_statistics_are_written_and_read_back_or_recomputed_for_an_older_table(tmp_path):
    rows = [{"scheme": name, "label": label} for name, label in
            (("baseline", "Data collection"), ("vision", "Vision only"), ("tactile_vision", "Tactile + vision"))]
    for name, outcomes in (("baseline", BASE), ("vision", VISION), ("tactile_vision", TOUCH)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "trials.jsonl").write_text("".join(json.dumps(o) + "\n" for o in outcomes))
    older = {"rows": rows, "max_attempts": 3}  # a table2.json from before the statistics were recorded
    recomputed = table2.read_statistics(older, tmp_path)
    assert recomputed == table2.statistics({"baseline": BASE, "vision": VISION, "tactile_vision": TOUCH}, 3)
    assert table2.read_statistics({**older, "statistics": {"kept": 1}}, tmp_path) == {"kept": 1}
    text = "\n".join(table2.statistics_lines(older, recomputed))
    assert "| Tactile + vision | 5 of 6: 83% (44-97%) | 5 of 6: 83% (44-97%) | 2.3 |" in text
    assert "| Vision only | 0 of 6: 0% (0-39%) | none lifted | 3.0 |" in text
    assert "| k = 1 | k = 2 | k = 3 |" in text and "| Tactile + vision | 17% | 50% | 83% |" in text
    # paired standard error: sqrt((3/6 + 1/6 - (2/6)^2) / 6) = sqrt(0.555556 / 6) = 0.304
    assert "- Tactile + vision against Data collection: 2 / 3 / 1 / 0; +33 +- 30 points; p = 0.625" in text


# --- the object bootstrap and the paired rule (issue 28) ---------------------------------------

def test_bootstrap_accuracy_of_identical_objects_has_no_spread():
    """Every object scores 3 of 4: every resample of whole objects scores 75%, so the interval is a point."""
    correct = [1, 1, 1, 0] * 5
    groups = np.repeat(np.arange(5), 4)
    result = bootstrap_accuracy(correct, groups, seed=3)
    assert result["accuracy"] == 0.75 and result["interval"] == pytest.approx((0.75, 0.75))
    assert result["objects"] == 5 and result["trials"] == 20


def test_bootstrap_accuracy_resamples_objects_not_trials():
    """Two objects, one all right and one all wrong, 50 trials each. Resampling whole objects draws
    (both right, mixed, both wrong) with probabilities 1/4, 1/2, 1/4, so the 95% interval spans
    0 to 1; a bootstrap over the 100 trials as if independent would give about 50 +- 10."""
    correct = [1] * 50 + [0] * 50
    groups = [0] * 50 + [1] * 50
    result = bootstrap_accuracy(correct, groups, resamples=4000, seed=0)
    assert result["accuracy"] == 0.5 and result["interval"] == pytest.approx((0.0, 1.0))


def test_paired_comparison_counts_discordant_trials_by_hand():
    """A right where B is wrong on 3 trials, B right where A is wrong on 1: A - B = 2 / 8 of the trials."""
    a = [1, 1, 1, 1, 0, 1, 0, 0]
    b = [0, 0, 0, 1, 1, 1, 0, 0]
    result = paired_comparison(a, b, groups=range(8), seed=1)
    assert result["difference"] == pytest.approx(0.25)
    assert (result["only_a"], result["only_b"]) == (3, 1)
    assert result["mcnemar_p"] == pytest.approx(mcnemar_p(3, 1)) == pytest.approx(0.625)
    assert result["interval"][0] <= 0.25 <= result["interval"][1]


def test_pairing_detects_a_difference_the_independent_errors_would_miss():
    """Rows that agree on every trial but one kind: B is A with 6 of its 60 right answers turned
    wrong, spread over 6 of the 12 objects. Unpaired, 60% against 50% over 120 trials is a
    difference of 1.1 combined standard errors; paired, every resample's difference is >= 0 and
    the interval lies above zero, so the rule says above."""
    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(12), 10)
    a = (rng.random(120) < 0.55).astype(int)
    b = a.copy()
    flipped = [np.flatnonzero((groups == g) & (a == 1))[0] for g in range(0, 12, 2)]
    b[flipped] = 0
    result = paired_comparison(a, b, groups, seed=2)
    assert result["difference"] == pytest.approx(6 / 120)
    assert (result["only_a"], result["only_b"]) == (6, 0)
    assert result["interval"][0] > 0 and result["verdict"] == ABOVE
    assert paired_comparison(b, a, groups, seed=2)["verdict"] == BELOW


def test_identical_rows_cannot_be_told_apart():
    correct = [1, 0, 1, 1, 0, 1]
    result = paired_comparison(correct, correct, groups=[0, 0, 1, 1, 2, 2])
    assert result["difference"] == 0 and result["interval"] == (0.0, 0.0) and result["verdict"] == UNDECIDED
    assert result["mcnemar_p"] == 1.0


def test_paired_comparison_is_deterministic_for_a_seed():
    rng = np.random.default_rng(5)
    a, b = rng.integers(0, 2, 60), rng.integers(0, 2, 60)
    groups = np.repeat(np.arange(15), 4)
    assert paired_comparison(a, b, groups, seed=7) == paired_comparison(a, b, groups, seed=7)


@pytest.mark.parametrize("a, b, groups", [([1, 0], [1], [0, 1]), ([], [], []), ([1, 0], [0, 1], [0])])
def test_paired_comparison_refuses_mismatched_trials(a, b, groups):
    with pytest.raises(ValueError, match="same, non-zero number of trials"):
        paired_comparison(a, b, groups)


def test_trials_needed_by_hand():
    """A margin of 5 points measured with a standard error of 5 points over 100 trials: at 80% power
    and 5% two-sided, (1.960 + 0.842)^2 = 7.849 times the trials: 785."""
    assert trials_needed(0.05, 0.05, 100) == 785
    # Half the standard error needs a quarter of the trials; a margin twice as large, the same.
    assert trials_needed(0.05, 0.025, 100) == trials_needed(0.10, 0.05, 100) == 197
    assert trials_needed(0.0, 0.05, 100) is None and trials_needed(-0.02, 0.05, 100) is None
    with pytest.raises(ValueError):
        trials_needed(0.05, 0.05, 0)
