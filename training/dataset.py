"""A torch Dataset streaming trials from the HDF5 shards (drake_grasp.dataset).

Nothing is loaded up front: each item reads only the keys its model needs, from a per-process
h5py handle (drake_grasp.dataset.Dataset reopens files after fork), so DataLoader workers stream in parallel.
Items are small uint8 / int16 arrays at the configured crop size; scaling to floats happens on
the training device (models.py), which keeps worker-to-trainer traffic small.

The sampler yields (position, epoch) pairs and the dataset seeds each item's augmentation from
(seed, epoch, trial), so the random crops do not depend on the number of workers or their order.
"""

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader, Sampler

from drake_grasp import modalities
from drake_grasp.dataset import Dataset
from training import transforms


def model_keys(name: str) -> tuple:
    """What a model's input `name` reads from a trial: an image modality at Ta and Tb, or the pose."""
    modality = modalities.get(name)
    if not modality.model_input:
        raise ValueError(f"modality {name!r} is recorded for analysis, not a model input")
    return modality.keys() if modality.kind == "pose" else (f"{name}/ta", f"{name}/tb")


def image_size(data_config, name: str):
    """The ImageSize (resize, crop) of a modality: by its kind (config.rgb, .depth, .gelsight)."""
    return getattr(data_config, SIZE_FIELDS[modalities.get(name).kind])


SIZE_FIELDS = {"color": "rgb", "depth": "depth", "tactile": "gelsight"}
modality_entry = modalities.get  # the registry's entry (GraspDataset's `modalities` argument shadows the module)


def valid_trials(store: Dataset) -> np.ndarray:
    """Indices of the trials with a label (valid, label 0 or 1)."""
    valid = store.column("valid").astype(bool) & (store.column("label") >= 0)
    return np.flatnonzero(valid)


class GraspDataset(torch.utils.data.Dataset):
    """Items of `trials` (dataset indices) with the inputs in `modalities`.

    An item is a dict: "rgb" (2, 3, S, S) uint8 [Ta, Tb]; "depth" (2, 1, S, S) float32 m;
    "gelsight_left" / "gelsight_right" (3, S, S) int16, Tb - Ta; "pose" (7,) float32;
    "label" () float32; "trial" () int64.
    """

    def __init__(self, directory, trials, modalities, data_config, *, train: bool, seed: int = 0, cache=None):
        self.store = Dataset(directory)
        self.trials = np.asarray(trials, dtype=np.int64)
        self.modalities = tuple(modalities)
        self._keys = {name: model_keys(name) for name in self.modalities}  # ValueError for unknown names
        self._registry = {name: modality_entry(name) for name in self.modalities}  # looked up once
        self.config = data_config
        self.train = train
        self.seed = seed
        self.cache = cache  # a training.cache.ResizedCache holding these trials, or None
        self._boxes = {}  # modality -> crop box, computed from the first image's shape

    def __len__(self) -> int:
        return len(self.trials)

    def size(self, modality: str):
        return image_size(self.config, modality)

    def _stored_box(self, modality):
        """The dataset's own box, where its camera is not the rig's (the real dataset:
        drake_grasp/dataset/real.py) and the config gives none."""
        stored = self.store.manifest.get("crop_boxes", {}).get(modality)
        return list(stored) if stored is not None and getattr(self.config, f"{modality}_crop_box") is None else None

    def _follows_grasp(self, modality) -> bool:
        return self._stored_box(modality) is None and transforms.crop_per_trial(self.config, modality)

    def _box(self, modality, image, grasp_pose):
        if self._follows_grasp(modality):  # the grasp window: a box of its own per trial
            return transforms.crop_box(self.config, modality, image.shape, grasp_pose)
        if modality not in self._boxes:
            stored = self._stored_box(modality)
            self._boxes[modality] = stored if stored is not None else transforms.crop_box(
                self.config, modality, image.shape)
        return self._boxes[modality]

    def resized(self, trial: int) -> dict:
        """Stage 1, deterministic: label, pose and per image modality its (2, S, S[, C]) [Ta, Tb]
        frames cropped to the workspace box and resized to S = resize (not yet windowed)."""
        if self.cache is not None:
            return self.cache.read(trial, self.modalities)
        keys = [key for modality in self.modalities for key in self._keys[modality]] + ["label"]
        cropped = [m for m in self.modalities if self._registry[m].table_crop]
        if any(self._follows_grasp(m) for m in cropped) and modalities.POSE_KEY not in keys:
            keys.append(modalities.POSE_KEY)
        raw = self.store.read(trial, keys)
        out = {"label": raw["label"]}
        for modality in self.modalities:
            if self._registry[modality].kind == "pose":
                out[modality] = raw[modalities.POSE_KEY]
                continue
            frames = [raw[key] for key in self._keys[modality]]
            box = (self._box(modality, frames[0], raw.get(modalities.POSE_KEY))
                   if self._registry[modality].table_crop else None)
            out[modality] = np.stack([transforms.resize_image(f, box=box, size=self.size(modality).resize)
                                      for f in frames])
        return out

    def __getitem__(self, item):
        """Stage 2: the random (training) or centre (evaluation) window and flip, seeded by
        (seed, epoch, trial); channels first; GelSight as Tb - Ta."""
        position, epoch = item if isinstance(item, tuple) else (item, 0)
        trial = int(self.trials[position])
        resized = self.resized(trial)
        rng = np.random.default_rng([self.seed, epoch, trial]) if self.train else None
        out = {"label": np.float32(resized["label"]), "trial": np.int64(trial)}
        for modality in self.modalities:
            kind = self._registry[modality].kind
            if kind == "pose":
                out[modality] = np.asarray(resized[modality], np.float32)
                continue
            size = self.size(modality)
            window = transforms.plan_window(size.resize, size.crop, rng, max_shift=size.max_shift, flip=size.flip)
            ta, tb = (transforms.take_window(frame, crop=size.crop, window=window) for frame in resized[modality])
            out[modality] = transforms.as_model_input(kind, ta, tb)
        return out


class EpochSampler(Sampler):
    """Yields (position, epoch): a fresh permutation per epoch when shuffling (seeded by
    (seed, epoch)); with `world_size` > 1, this rank's share of it (torch.distributed)."""

    def __init__(self, length: int, *, shuffle: bool, seed: int = 0, rank: int = 0, world_size: int = 1):
        self.length, self.shuffle, self.seed = length, shuffle, seed
        self.rank, self.world_size = rank, world_size
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def _order(self) -> np.ndarray:
        if not self.shuffle:
            return np.arange(self.length)
        return np.random.default_rng([self.seed, self.epoch]).permutation(self.length)

    def __iter__(self):
        order = self._order()
        if self.world_size > 1:  # pad so every rank gets the same count, as DistributedSampler does
            per_rank = -(-self.length // self.world_size)
            order = np.resize(order, per_rank * self.world_size)[self.rank::self.world_size]
        return iter([(int(position), self.epoch) for position in order])

    def __len__(self) -> int:
        return -(-self.length // self.world_size) if self.world_size > 1 else self.length


def _worker_init(_):
    # Each worker is one process on one core: no intra-op threads fighting the trainer.
    torch.set_num_threads(1)
    cv2_threads(1)


def cv2_threads(n: int) -> None:
    cv2.setNumThreads(n)



def make_loader(dataset: GraspDataset, *, batch_size: int, shuffle: bool, seed: int, num_workers: int,
                pin_memory: bool = False, rank: int = 0, world_size: int = 1, drop_last: bool = False):
    sampler = EpochSampler(len(dataset), shuffle=shuffle, seed=seed, rank=rank, world_size=world_size)
    # The loader draws its workers' base seed from `generator`, not torch's global one (the
    # augmentation does not use it: GraspDataset seeds from (seed, epoch, trial)).
    if num_workers:
        # The workers are forked, and a fork inherits OpenCV's thread pool without its threads: a
        # child that then calls cv2.setNumThreads (_worker_init) waits forever on threads it does
        # not have (seen after a study ran in the same process). One thread here first, so the
        # parent's pool has no threads to lose.
        cv2_threads(1)
    return DataLoader(dataset, batch_size=batch_size, sampler=sampler, num_workers=num_workers,
                      generator=torch.Generator().manual_seed(seed),
                      persistent_workers=num_workers > 0, worker_init_fn=_worker_init if num_workers else None,
                      pin_memory=pin_memory, drop_last=drop_last,
                      prefetch_factor=4 if num_workers else None)
