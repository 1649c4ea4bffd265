"""Object-wise train/test splits (paper, section 6.1): each object is in one set only.

Split k shuffles the distinct object ids with a generator seeded by (seed, k) and holds out
round(test_fraction * objects) of them (at least one, and at least one left for training).
"""

import dataclasses as dc

import numpy as np


@dc.dataclass(frozen=True)
class Split:
    index: int
    train_objects: tuple
    test_objects: tuple
    train_trials: np.ndarray  # dataset indices
    test_trials: np.ndarray

    def summary(self) -> dict:
        return {"split": self.index, "train_objects": list(self.train_objects),
                "test_objects": list(self.test_objects),
                "train_trials": len(self.train_trials), "test_trials": len(self.test_trials)}


def object_splits(trials, object_ids, *, splits: int, test_fraction: float, seed: int) -> list:
    """`splits` object-wise splits of `trials` (dataset indices); `object_ids[i]` is trial i's object."""
    trials = np.asarray(trials, dtype=np.int64)
    objects_of_trials = np.asarray(object_ids)[trials]
    objects = np.unique(objects_of_trials)  # sorted: the split depends only on the seed
    if len(objects) < 2:
        raise ValueError(f"an object-wise split needs at least 2 objects, the data has {len(objects)}")
    n_test = min(max(1, round(test_fraction * len(objects))), len(objects) - 1)
    result = []
    for k in range(splits):
        order = np.random.default_rng([seed, k]).permutation(len(objects))
        test = tuple(sorted(objects[order[:n_test]].tolist()))
        train = tuple(sorted(objects[order[n_test:]].tolist()))
        in_test = np.isin(objects_of_trials, test)
        result.append(Split(k, train, test, trials[~in_test], trials[in_test]))
    return result
