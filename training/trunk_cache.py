"""A frozen trunk's output, computed once per trial and view (issue 28).

With model.freeze_trunk a trunk's weights never change, so what it makes of one trial's image is
fixed once the image is. Computing it once per trial, instead of once per optimiser step, is
what lets a 2-core CPU train the rest of a network (the map readers and the head, models.py) for
thousands of steps. A view is one crop window and flip of the trial's images: view 0 is the
evaluation transform (the centre window, no flip); views 1..V-1 are training augmentations,
drawn exactly as GraspDataset draws them for epoch v (training/dataset.py, seeded by (seed, v,
trial)), so data.<modality>.max_shift and .flip bound them as they bound a trunk being trained.

Layout of a cache folder:
    <modality>.npy   (trials, views, frames, D, h, w) float16: a camera's [Ta, Tb], a pad's Tb - Ta
    cache.json       its key (the dataset's shard checksums, the trials, the data config, the
                     backbone and the weights' identity, the views), the trial list; written
                     last and whole, so a folder without it is never taken as finished
A folder is reused when its key matches and rebuilt otherwise. float16 keeps the maps to half
the bytes (0.1% relative precision: below anything the heads can resolve; the trunk itself
ran in float32).
"""

import dataclasses as dc
import hashlib
import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from drake_grasp import modalities as registry
from drake_grasp import storage
from drake_grasp.dataset import Dataset
from drake_grasp.dataset.schema import file_sha256
from training import pretrained
from training.cache import built_key
from training.dataset import GraspDataset

META = "cache.json"
VIEW_SEED = 0x56696577  # "View": the augmented views' own stream, apart from any run's seed


def image_modalities(variants) -> tuple:
    """The image modalities (not the pose) read by any of `variants` (tuples of modality names)."""
    names = {m for variant in variants for m in variant}
    return tuple(m for m in registry.MODALITIES if m in names and not registry.get(m).is_vector)


def weights_identity(model_config) -> str:
    """What the trunk's weights are: the pinned digest of a packaged file, else the file's own."""
    if model_config.weights == "imagenet" and model_config.backbone in pretrained.PACKAGED:
        return pretrained.PACKAGED[model_config.backbone]["sha256"]
    if model_config.weights == "imagenet":
        from training.models import imagenet_weights_path

        return file_sha256(imagenet_weights_path(model_config.backbone))
    return file_sha256(Path(model_config.weights))


def _key(directory, trials, config, modalities, views: int) -> dict:
    store = Dataset(directory)
    fields = {"shards": [(s["file"], s.get("sha256", "")) for s in store.shards],
              "trials": hashlib.sha256(np.asarray(trials, np.int64).tobytes()).hexdigest(),
              "data": _data_fields(config.data),
              "backbone": config.model.backbone, "trunk_stride": config.model.trunk_stride,
              "weights": weights_identity(config.model),
              "modalities": list(modalities), "views": views}
    return json.loads(json.dumps(fields))


def _data_fields(data_config) -> dict:
    """The data config's fields that change an image (not how it is loaded)."""
    return {k: v for k, v in dc.asdict(data_config).items() if k not in ("num_workers", "resize_cache")}


class TrunkCache:
    """Read access to a built cache folder: `maps(modality, rows)`, rows of `row_of`."""

    def __init__(self, folder):
        self.folder = Path(folder)
        meta = json.loads((self.folder / META).read_text())
        self.trials = np.asarray(meta["trial_list"], np.int64)
        self.views = int(meta["key"]["views"])
        self.modalities = tuple(meta["key"]["modalities"])
        self.row_of = {int(t): row for row, t in enumerate(self.trials)}
        self._arrays = {}

    def rows(self, trials) -> np.ndarray:
        return np.array([self.row_of[int(t)] for t in trials], np.int64)

    def array(self, modality: str) -> np.ndarray:
        if modality not in self._arrays:
            self._arrays[modality] = np.load(self.folder / f"{modality}.npy", mmap_mode="r")
        return self._arrays[modality]


def build_trunk_cache(directory, trials, config, folder, *, variants, views: int = 1, resize_cache=None,
                      progress: bool = True) -> TrunkCache:
    """Writes (or reuses) the trunk outputs of `trials` for the image modalities of `variants`
    with views 0..views-1; returns the cache. `resize_cache`: a ResizedCache of those trials."""
    from training.models import GraspNet

    folder = Path(folder)
    names = image_modalities(variants)
    key = _key(directory, trials, config, names, views)
    if built_key(folder / META) == key:
        return TrunkCache(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / META).unlink(missing_ok=True)  # a half-written cache must never look finished
    net = GraspNet("trunk cache", config.model, inputs=names).eval()  # every trunk, as training builds it
    arrays = {}
    bar = tqdm(total=len(trials) * views, desc="trunk cache", disable=not progress, unit="trial")
    with torch.no_grad():
        for view in range(views):
            dataset = GraspDataset(directory, trials, names, config.data, train=view > 0, seed=VIEW_SEED,
                                   cache=resize_cache)
            for start in range(0, len(trials), 32):
                batch = torch.utils.data.default_collate([dataset[(k, view)] for k in
                                                          range(start, min(start + 32, len(trials)))])
                for name, maps in net.trunk_maps(batch).items():
                    maps = maps.to(torch.float16).numpy()
                    if name not in arrays:
                        _require_space(folder, maps[0].nbytes * len(trials) * views, len(trials))
                        arrays[name] = np.lib.format.open_memmap(folder / f"{name}.npy", mode="w+", dtype=np.float16,
                                                                 shape=(len(trials), views, *maps.shape[1:]))
                    arrays[name][start:start + len(maps), view] = maps
                bar.update(len(batch["label"]))
    bar.close()
    for array in arrays.values():
        array.flush()
    storage.write_json(folder / META, {"key": key, "trial_list": np.asarray(trials).tolist()})
    return TrunkCache(folder)


def _require_space(folder: Path, needed: int, rows: int) -> None:
    present = sum(path.stat().st_size for path in folder.glob("*.npy"))
    storage.require_space(folder, max(0, needed - present), f"the trunk cache ({rows} trials)")
