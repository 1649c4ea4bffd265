"""A digest of a study's results, stage by stage, to prove that a change of code changed none.

`study_digest(DIR)` hashes what a study decided, never how long it took:
- collect: every dataset of every shard (labels, theta, poses, images, pressure maps, outcomes)
  except `timings/`, in trial order;
- collect_labels: only each trial's object, validity and label, in trial order;
- table1: each row's mean and standard error;
- table2: each scheme's trials (status, success, closures, scores, thetas, lift, placement,
  simulated time), without wall-clock fields.
The smoke study's digest is pinned by a test (tests/golden/smoke_digest.json): a refactoring
that claims to change no result must leave it as it is. Machines round differently (OpenBLAS,
numpy and torch pick their kernels by CPU: docs/decisions.md, "The smoke digest differs between
machines"), so the pin holds one whole digest per kind of machine it was measured on
(`machine_kind`), which a machine of that kind must give exactly; a machine of a kind not
measured must give the pinned outcomes (labels and Table 1), which roundings in the last bits do
not move. `unmeasured_digest` applies that rule.

    python -m studies.reproduction.digest DIR [--write FILE] [--datasets]

`--datasets` lists a hash per dataset name over all shards, to find which of a collection's
datasets differs between two runs (machines, commits).
"""

import argparse
import hashlib
import json
from pathlib import Path

import h5py
import numpy as np

WALL_CLOCK_FIELDS = ("wall_s", "score_s")
LABEL_DATASETS = ("trial_index", "object_id", "valid", "label")  # what a trial decided, no float
OUTCOME_STAGES = ("collect_labels", "table1")  # the part of a digest every machine must share


def _hash_json(value) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:16]


def _recorded_datasets(folder: Path):
    """(name, bytes) of every recorded dataset, shard by shard in trial order, names sorted."""
    manifest = json.loads((folder / "manifest.json").read_text())
    for shard in sorted(manifest["shards"].values(), key=lambda entry: entry["first"]):
        with h5py.File(folder / shard["file"], "r") as f:
            names = []
            f.visititems(lambda name, item, names=names: names.append(name)
                         if isinstance(item, h5py.Dataset) else None)
            for name in sorted(n for n in names if not n.startswith("timings/")):
                data = f[name][()]
                if data.dtype.kind == "O":  # strings
                    yield name, json.dumps([v.decode() if isinstance(v, bytes) else v for v in data]).encode()
                else:
                    yield name, np.ascontiguousarray(data).tobytes()


def collection_digest(folder: Path, names=None) -> str:
    """Every recorded dataset's bytes, or only those whose name is in `names`."""
    digest = hashlib.sha256()
    for name, data in _recorded_datasets(folder):
        if names is None or name in names:
            digest.update(name.encode())
            digest.update(data)
    return digest.hexdigest()[:16]


def dataset_digests(folder: Path) -> dict:
    """A hash per dataset name over all shards: which datasets two collections disagree on."""
    digests = {}
    for name, data in _recorded_datasets(folder):
        digests.setdefault(name, hashlib.sha256()).update(data)
    return {name: digest.hexdigest()[:16] for name, digest in sorted(digests.items())}


def table1_digest(folder: Path) -> str:
    table = json.loads((folder / "table1.json").read_text())
    return _hash_json([[row["key"], row["mean"], row["stderr"]] for row in table["rows"]])


def table2_digest(folder: Path) -> str:
    schemes = {}
    for trials in sorted(folder.glob("*/trials.jsonl")):
        outcomes = [json.loads(line) for line in trials.read_text().splitlines() if line.strip()]
        schemes[trials.parent.name] = [{k: v for k, v in o.items() if k not in WALL_CLOCK_FIELDS} for o in outcomes]
    return _hash_json(schemes)


def study_digest(study_dir) -> dict:
    study_dir = Path(study_dir)
    collect = study_dir / "collect"
    return {"collect": collection_digest(collect), "collect_labels": collection_digest(collect, LABEL_DATASETS),
            "table1": table1_digest(study_dir / "table1"), "table2": table2_digest(study_dir / "table2")}


def machine_kind() -> dict:
    """What decides how this machine rounds: the CPU, OpenBLAS's kernel for it, the widest SIMD
    loops numpy dispatches to and torch's CPU capability (each picked at run time by CPU)."""
    import numpy
    import torch
    from threadpoolctl import threadpool_info  # scikit-learn's dependency, so always installed

    from training.machine import cpu_model  # torch, which this function reads anyway

    features = numpy._core._multiarray_umath.__cpu_features__
    widest = [name for name in ("AVX512_SPR", "AVX512_ICL", "AVX512_SKX", "AVX512F", "AVX2", "AVX", "SSE42")
              if features.get(name)]
    blas = sorted({f"{i['internal_api']}:{i.get('architecture')}" for i in threadpool_info()
                   if i.get("user_api") == "blas"})
    return {"cpu": cpu_model(), "blas": ",".join(blas) or "none", "numpy_simd": widest[0] if widest else "baseline",
            "torch": torch.backends.cpu.get_cpu_capability()}


def unmeasured_digest(digest: dict, golden_file, kind: dict | None = None) -> str | None:
    """None when `digest` passes the pin in `golden_file`, else why not, for the test's message.

    The pin ({"measured": [{"machine", "kind", "digest"}]}) must hold exactly where it was
    measured on a machine of this `kind` (default: `machine_kind()`); on a kind never measured,
    only the outcome stages (OUTCOME_STAGES) must equal those every measured kind gave."""
    kind = machine_kind() if kind is None else kind
    measured = json.loads(Path(golden_file).read_text())["measured"]
    same_kind = [entry for entry in measured if entry.get("kind") == kind]
    if same_kind:
        if any(entry["digest"] == digest for entry in same_kind):
            return None
        lines = [f"the digest {digest} is not the one measured on this kind of machine ({kind}) in {golden_file}:"]
        checked = same_kind
    else:
        pinned = [{s: entry["digest"].get(s) for s in OUTCOME_STAGES} for entry in measured]
        if all(outcome == pinned[0] for outcome in pinned) and {s: digest.get(s) for s in OUTCOME_STAGES} == pinned[0]:
            return None
        lines = [f"on a kind of machine not measured in {golden_file} ({kind}), the outcomes "
                 f"({', '.join(OUTCOME_STAGES)}) of {digest} are not the pinned ones:"]
        checked = measured
    for entry in checked:
        stages = [stage for stage in entry["digest"] if entry["digest"][stage] != digest.get(stage)]
        lines.append(f"  {entry['machine']}: differs in {', '.join(stages)}")
    lines.append("a changed result, or a machine that rounds otherwise: compare the collections with "
                 "`python -m studies.reproduction.digest DIR --datasets`")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study_dir")
    parser.add_argument("--write", help="also write the digest to this JSON file")
    parser.add_argument("--datasets", action="store_true",
                        help="print a hash per collection dataset instead (DIR is a study or a collection)")
    args = parser.parse_args(argv)
    if args.datasets:
        folder = Path(args.study_dir)
        print(json.dumps(dataset_digests(folder / "collect" if (folder / "collect").is_dir() else folder), indent=1))
        return 0
    digest = study_digest(args.study_dir)
    print(json.dumps({"kind": machine_kind(), "digest": digest}, indent=1))
    if args.write:
        Path(args.write).write_text(json.dumps(digest, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
