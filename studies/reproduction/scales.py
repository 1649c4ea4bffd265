"""How big a study is: the `small` laptop run, the `paper` run, and a minutes-long `smoke` check.

Every figure that differs from the paper is a budget decision stated here and in the report:
the paper collected 9,269 grasps on 106 objects, trained ResNet-50s at 224 px for 20 epochs,
and grasped each of 12 held-out objects 10 times with at most ~50 closures per trial.
"""

import dataclasses as dc

from drake_grasp.selection.regrasp_policy import DEFAULT_REGRASPS
from drake_grasp.stats import ALPHA, POWER, detectable_difference, pairs_needed
from training.config import FRONT_CROP_CPU
from training.variants import VARIANTS

# The smallest difference in Table 2 success worth detecting (issue 15): the scales state what
# their paired trials can detect and what this needs; the sizes themselves are the lead's
# decision, measured against time (docs/decisions.md, "Table 2 statistics and honest verdicts").
TARGET_DIFFERENCE = 0.15


@dc.dataclass(frozen=True)
class StudyScale:
    name: str
    trials: int  # collected grasps on the training objects
    shard_size: int  # trials per shard: the collector cycles objects shard by shard
    train_config: str  # training preset or YAML (training/config.py), for Table 1 and the retraining
    train_overrides: tuple = ()  # 'section.key=value' strings applied on top
    trials_per_object: int = 10  # Table 2 trials per held-out object
    max_attempts: int = 50  # closures per Table 2 trial before it gives up
    threshold: float = 0.9  # lift when the model predicts at least this (the paper's)
    objects: str = "train"  # collect on: train | comma-separated ids
    heldout: str = "heldout"  # Table 2 on: heldout | comma-separated ids
    seed: int = 0  # the dataset's and the evaluation's seed
    networks: tuple = tuple(VARIANTS)  # Table 1 rows that are trained networks: every one of the registry
    # Regrasping (issue 32): regrasp trials paired with the collection's, the regrasp models, and
    # their policy in Table 2 with at most `regrasps` regrasps (`drake-grasp study --regrasp` turns
    # it on at any scale).
    regrasp: bool = False
    regrasps: int = DEFAULT_REGRASPS
    summary: str = ""

    def __post_init__(self):
        if self.trials <= 0 or self.shard_size <= 0 or self.trials_per_object <= 0 or self.max_attempts <= 0:
            raise ValueError(f"scale {self.name}: trials, shard size, trials per object and max attempts "
                             f"must be positive")


SCALES = {
    # 8 grasps of each of the 106 training objects (two shards of 4 per object), the cpu training
    # preset, and 3 trials of each held-out object with at most 25 closures. The grasps are sized
    # by power (issue 28): on 636 grasps (600 valid) the camera-visible ceiling beat chance by 11.2
    # points with a paired bootstrap standard error of 4.4, which needs about 727 valid test
    # trials to be detected by the paired rule with 80% power (stats.trials_needed); at the 94%
    # of grasps that were valid that is 771 grasps, rounded up to whole shards of every object:
    # 848 (docs/decisions.md, "Statistics that can detect a camera row (issue 28)"). The earlier
    # 318 could not detect it. Table 2's trials per
    # object were sized by power within issue 15's 45 minutes at the rates of 2026-12-15: 15
    # points would need 176 pairs (about 15 per object, an hour and a half of Table 2 alone), so
    # the small scale took the most that kept the study within 45 minutes then, 3 (36 pairs, 34
    # points detectable; docs/decisions.md, "Table 2 statistics and honest verdicts"). With 318
    # grasps it took 59 minutes on a clean clone at 187fd08. At 848 grasps, with Table 2 running
    # every model under both probability rules, the measured rates (pipeline.py) gave about 92
    # minutes on 2 cores, and the whole study took 96 on a clean clone on 2026-12-25 (its
    # collection sharing the cores with other work; docs/reproducibility.md, "Timings"): no
    # Table 2 size meets issue 15's 45 minutes (tests/test_study.py marks it). Regrasping (issue 32)
    # is off here: at the measured rates (pipeline.py) its 848 regrasp trials, three models and six
    # Table 2 rows would add about 65 minutes on 2 cores (50 of them collecting); `--regrasp` runs it.
    "small": StudyScale(
        name="small", trials=848, shard_size=4, train_config="cpu", trials_per_object=3, max_attempts=25,
        summary=f"848 grasps (8 per training object), cpu training preset (frozen ImageNet EfficientNet-Lite0 "
                f"trunks, heads trained for a step budget, cameras at {FRONT_CROP_CPU} px, GelSight at 48 px), "
                "Table 1 by 5-fold object-wise cross-validation, Table 2 with 3 trials per held-out object and at "
                "most 25 closures"),
    # The paper's numbers: 9,269 grasps, its training procedure (the gpu preset: the packaged
    # ImageNet EfficientNet-Lite0 trunk fine-tuned at 256/224 px for 20 epochs; the paper's
    # ResNet-50 ImageNet weights are in no installable package), 10 trials per held-out object, at
    # most 50 closures (the paper's longest trial took 45).
    "paper": StudyScale(
        name="paper", trials=9269, shard_size=16, train_config="gpu", trials_per_object=10, max_attempts=50,
        regrasp=True,
        summary="9,269 grasps on the 106 training objects, the paper's training procedure (gpu preset), "
                "Table 2 with 10 trials per held-out object and at most 50 closures"),
    # The whole pipeline in a few minutes, for tests and for checking an installation: 6 training
    # objects, the 32-pixel `tiny` training config, two networks, 2 held-out objects.
    "smoke": StudyScale(
        name="smoke", trials=12, shard_size=2, train_config="tiny", trials_per_object=1, max_attempts=2,
        objects="train:6", heldout="heldout:2", networks=("tactile_vision", "vision"),
        summary="12 grasps on 6 training objects, the 32 px tiny config, two networks, 1 trial on each "
                "of 2 held-out objects with at most 2 closures: a pipeline check, not a result"),
}


def power_summary(name: str, pairs: int) -> str:
    """What `pairs` paired Table 2 trials per comparison can detect, and what TARGET_DIFFERENCE
    needs: McNemar's test sized by Connor (1987) under drake_grasp.stats.assumed_discordance."""
    detectable = detectable_difference(pairs)
    can = (f"detect a difference in success of {100 * detectable:.0f} points or more" if detectable is not None
           else f"are too few to detect any difference (that needs at least {pairs_needed(1.0)})")
    return (f"The {name} scale's {pairs} paired Table 2 trials per comparison {can} at two-sided p < {ALPHA} "
            f"with {100 * POWER:.0f}% power; {100 * TARGET_DIFFERENCE:.0f} points needs "
            f"{pairs_needed(TARGET_DIFFERENCE)} paired trials "
            f"(McNemar's test sized by Connor 1987, assuming the two schemes' outcomes independent at success "
            f"rates about 50%, the most discordant case; trials paired on the same placements need fewer)")


def get_scale(name: str, **changes) -> StudyScale:
    if name not in SCALES:
        raise ValueError(f"--scale must be one of {', '.join(SCALES)}, got {name!r}")
    return dc.replace(SCALES[name], **{k: v for k, v in changes.items() if v is not None})


def resolve_object_ids(text: str) -> tuple:
    """train | heldout | train:N / heldout:N (the first N) | comma-separated ids."""
    # Imported when used: the command line reads SCALES to build `drake-grasp --help`, and the
    # object library takes about a second to import.
    from drake_grasp.objects import resolve_objects

    split, _, count = text.partition(":")
    if split in ("train", "heldout") and count:
        if not count.isdigit() or int(count) <= 0:
            raise ValueError(f"objects {text!r}: expected {split}:N with N a positive integer")
        return resolve_objects(split)[:int(count)]
    return resolve_objects(text)
