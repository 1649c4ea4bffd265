"""An optional on-disk cache of the deterministic first transform stage (table crop + resize).

Table 1 trains 7 networks x 3 splits x E epochs over the same trials; decoding full-size images
from the shards and resizing them again each time costs a CPU core a fifth of its work on the
2-core CPU preset. With `data.resize_cache: true` one pass writes every trial's resized [Ta, Tb]
frames to memory-mapped .npy files (about 80 kB a trial at 56 x 56: 0.75 GB for 9,269 trials),
and training reads rows from them (the page cache does the rest; nothing is loaded whole). Only
the random window and flip remain per item, so items are identical with and without the cache.

A cache folder is reused when its key (the dataset's shard checksums, the trials, the sizes and
crop boxes) matches, and rebuilt otherwise. cache.json, which makes a folder a finished cache, is
written last and whole; the free space for every array is checked before the first is mapped (a
memory map that cannot grow on a full disk kills the process with SIGBUS).
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from drake_grasp import modalities as registry
from drake_grasp import storage
from drake_grasp.dataset import Dataset
from training.dataset import GraspDataset, image_size


def cached_modalities(store: Dataset) -> tuple:
    """Every model input the dataset records (a network may read any of them)."""
    return tuple(name for name in store.modalities() if registry.get(name).model_input)

META = "cache.json"


class _Resized(torch.utils.data.Dataset):
    def __init__(self, dataset: GraspDataset):
        self.dataset = dataset

    def __len__(self):
        return len(self.dataset)

    def __getitem__(self, position):
        return self.dataset.resized(int(self.dataset.trials[position]))


def _key(directory, trials, data_config) -> dict:
    store = Dataset(directory)
    shards = [(s["file"], s.get("sha256", "")) for s in store.shards]
    sizes = {m: [image_size(data_config, m).resize] for m in cached_modalities(store) if m != "pose"}
    fields = {"shards": shards, "sizes": sizes, "rgb_crop_box": data_config.rgb_crop_box,
              "depth_crop_box": data_config.depth_crop_box, "rgb_camera": vars(data_config.rgb_camera),
              "depth_camera": vars(data_config.depth_camera),
              "crop_region": [data_config.crop_x_m, data_config.crop_y_m, data_config.crop_z_m],
              "crop_about": [data_config.crop_about, data_config.grasp_window_m],
              "trials": hashlib.sha256(np.asarray(trials, np.int64).tobytes()).hexdigest()}
    return json.loads(json.dumps(fields))


class ResizedCache:
    """Read access to a built cache folder (memory maps opened lazily, per process)."""

    def __init__(self, folder):
        self.folder = Path(folder)
        meta = json.loads((self.folder / META).read_text())
        self.trials = np.asarray(meta["trial_list"], np.int64)
        self.row_of = {int(t): row for row, t in enumerate(self.trials)}
        self._arrays = {}

    def _array(self, name):
        if name not in self._arrays:
            self._arrays[name] = np.load(self.folder / f"{name}.npy", mmap_mode="r")
        return self._arrays[name]

    def read(self, trial: int, modalities) -> dict:
        row = self.row_of[int(trial)]
        out = {"label": self._array("label")[row]}
        for modality in modalities:
            out[modality] = np.asarray(self._array(modality)[row])
        return out


def build_cache(directory, trials, data_config, folder, *, num_workers: int = 0, progress: bool = True) -> ResizedCache:
    """Writes (or reuses) the cache of `trials` in `folder`; returns it."""
    folder = Path(folder)
    key = _key(directory, trials, data_config)
    meta_path = folder / META
    if built_key(meta_path) == key:
        return ResizedCache(folder)
    folder.mkdir(parents=True, exist_ok=True)
    meta_path.unlink(missing_ok=True)  # a half-written cache must never look finished
    dataset = GraspDataset(directory, trials, cached_modalities(Dataset(directory)), data_config, train=False)
    # Resizing draws nothing at random; the generator only keeps the loader off torch's global one.
    loader = torch.utils.data.DataLoader(_Resized(dataset), batch_size=None, num_workers=num_workers,
                                         generator=torch.Generator().manual_seed(0))
    arrays = {}
    for row, item in enumerate(tqdm(loader, total=len(dataset), desc="resize cache", disable=not progress,
                                    unit="trial")):
        if row == 0:
            _require_space(folder, item, len(dataset))
        for name, value in item.items():
            value = np.asarray(value)
            if name not in arrays:
                arrays[name] = np.lib.format.open_memmap(folder / f"{name}.npy", mode="w+", dtype=value.dtype,
                                                         shape=(len(dataset), *value.shape))
            arrays[name][row] = value
    for array in arrays.values():
        array.flush()
    storage.write_json(meta_path, {"key": key, "trial_list": np.asarray(trials).tolist()})
    return ResizedCache(folder)


def built_key(meta_path: Path):
    """The key of a finished cache (None: none, or an unreadable cache.json, rebuilt)."""
    try:
        return json.loads(meta_path.read_text()).get("key")
    except (OSError, ValueError, AttributeError):
        return None


def _require_space(folder: Path, item: dict, rows: int) -> None:
    """Every array's bytes, less what the folder's arrays already take (a rebuild overwrites them)."""
    needed = rows * sum(np.asarray(value).nbytes for value in item.values())
    present = sum(path.stat().st_size for path in folder.glob("*.npy"))
    storage.require_space(folder, max(0, needed - present), f"the resize cache ({rows} trials)")
