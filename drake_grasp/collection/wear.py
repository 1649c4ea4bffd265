"""Sensor wear: when each GelSight gel is replaced over a dataset.

The paper (Section 6.1) attributes the left and right sensors' different accuracies to one gel
being replaced more often "due to tearing and slippage". It gives no counts, so we assume
replacements as a Poisson process in the trial count with a mean of 3,000 trials between
replacements on the left and 900 on the right: over the paper's 9,269 trials about 3 left and
10 right gels. The schedule depends on the dataset seed alone (never on workers or order), so
trial i always sees the same gels.
"""

import functools

import numpy as np

MEAN_TRIALS_BETWEEN_REPLACEMENTS = {"left": 3000.0, "right": 900.0}
_HORIZON_TRIALS = 1_000_000  # schedules are drawn this far ahead (cheap: a few thousand events)
_SIDE_STREAM = {"left": 101, "right": 202}


@functools.lru_cache(maxsize=16)
def replacement_trials(dataset_seed: int, side: str) -> np.ndarray:
    """Sorted trial indices at which `side`'s gel is replaced (it is new from that trial on)."""
    rng = np.random.default_rng([int(dataset_seed), _SIDE_STREAM[side]])
    mean = MEAN_TRIALS_BETWEEN_REPLACEMENTS[side]
    gaps = rng.exponential(mean, size=int(2 * _HORIZON_TRIALS / mean) + 16)
    events = np.ceil(np.cumsum(gaps)).astype(np.int64)
    return events[events < _HORIZON_TRIALS]


def gel_generations(dataset_seed: int, trial_index: int) -> tuple:
    """(left, right) gel generation in use at trial `trial_index` (0 = the first gel)."""
    return tuple(int(np.searchsorted(replacement_trials(dataset_seed, side), trial_index, side="right"))
                 for side in ("left", "right"))
