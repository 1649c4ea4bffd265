"""A digest of a study's results, stage by stage, to prove that a change of code changed none.

`study_digest(DIR)` hashes what a study decided, never how long it took:
- collect: every dataset of every shard (labels, theta, poses, images, pressure maps, outcomes)
  except `timings/`, in trial order;
- table1: each row's mean and standard error;
- table2: each scheme's trials (status, success, closures, scores, thetas, lift, placement,
  simulated time), without wall-clock fields.
The smoke study's digest is pinned by a test (tests/golden/smoke_digest.json): a refactoring
that claims to change no result must leave it as it is. The pin lists one digest per kind of
machine it was measured on, because OpenBLAS's CPU-chosen kernels round differently
(docs/decisions.md); `unmeasured_digest` says whether a digest is one of them.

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


def collection_digest(folder: Path) -> str:
    digest = hashlib.sha256()
    for name, data in _recorded_datasets(folder):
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
    return {"collect": collection_digest(study_dir / "collect"), "table1": table1_digest(study_dir / "table1"),
            "table2": table2_digest(study_dir / "table2")}


def unmeasured_digest(digest: dict, golden_file) -> str | None:
    """None when `digest` is one of those measured in `golden_file` ({"measured": [{"machine",
    "digest"}]}), else what differs from each, for the test's failure message."""
    measured = json.loads(Path(golden_file).read_text())["measured"]
    if any(entry["digest"] == digest for entry in measured):
        return None
    lines = [f"the digest {digest} is none of those measured in {golden_file}:"]
    for entry in measured:
        stages = [stage for stage in entry["digest"] if entry["digest"][stage] != digest.get(stage)]
        lines.append(f"  {entry['machine']}: differs in {', '.join(stages)}")
    lines.append("a changed result, or a new kind of machine: compare the collections with "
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
    print(json.dumps(digest, indent=1))
    if args.write:
        Path(args.write).write_text(json.dumps(digest, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
