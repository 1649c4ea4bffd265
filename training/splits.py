"""Object-wise train/test splits (paper, section 6.1): each object is in one set only.

`object_folds` deals the objects into k folds (every object tested once, issue 28), the default
of Table 1; `object_splits` draws the paper's random splits, which the temperature's hold-out uses.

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


def object_folds(trials, object_ids, *, folds: int, seed: int) -> list:
    """Object-wise k-fold cross-validation of `trials` (dataset indices; `object_ids[i]` is trial
    i's object): the distinct objects, shuffled by a generator seeded by (seed, "folds"), are
    dealt into `folds` groups of sizes differing by at most one; fold k tests on group k and
    trains on the rest. Every object is tested in exactly one fold and is never on both sides
    of one (issue 28: each test trial is predicted once, so rows pair trial by trial)."""
    trials = np.asarray(trials, dtype=np.int64)
    objects_of_trials = np.asarray(object_ids)[trials]
    objects = np.unique(objects_of_trials)
    if not 2 <= folds <= len(objects):
        raise ValueError(f"object-wise {folds}-fold cross-validation needs 2 <= folds <= objects; the data has "
                         f"{len(objects)} object{'s' if len(objects) != 1 else ''}")
    order = np.random.default_rng([seed, 0x466F6C64]).permutation(len(objects))  # "Fold": apart from splits'
    groups = np.array_split(objects[order], folds)
    result = []
    for k, group in enumerate(groups):
        test = tuple(sorted(group.tolist()))
        in_test = np.isin(objects_of_trials, test)
        train = tuple(sorted(set(objects.tolist()) - set(test)))
        result.append(Split(k, train, test, trials[~in_test], trials[in_test]))
    return result


def evaluation_splits(trials, object_ids, evaluate) -> list:
    """Table 1's splits of `trials` by the config's `evaluate` section (training/config.py
    EvalConfig): k-fold with k = evaluate.splits, or the paper's random splits."""
    if evaluate.cross_validation == "kfold":
        return object_folds(trials, object_ids, folds=evaluate.splits, seed=evaluate.seed)
    return object_splits(trials, object_ids, splits=evaluate.splits, test_fraction=evaluate.test_fraction,
                         seed=evaluate.seed)
