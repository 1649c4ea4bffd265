"""Every stage of the study survives kill -9 (issue 19): the smoke study is killed with SIGKILL
inside each of its five stages in turn, one folder throughout, and the run that finally completes
it has the digest of an uninterrupted run (tests/golden/smoke_digest.json, which test_study.py
checks against a run that was never interrupted).

Each kill is placed with drake_grasp/storage.py's fault hook (DRAKE_GRASP_KILL_AT): the whole
process group (the study and its workers) dies the moment the named file is complete under its
partial name but not yet renamed into place, i.e. in the middle of the stage's work, with a
half-done write on disk. The test costs about one smoke study plus six process starts."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from drake_grasp.locking import LOCK
from drake_grasp.storage import KILL_AT, PARTIAL_PATTERN
from studies.reproduction.digest import study_digest, unmeasured_digest
from studies.reproduction.pipeline import STAGES

ROOT = Path(__file__).resolve().parents[1]
# (stage, the file whose write is cut short): a point well inside each stage of the smoke scale
# (12 trials in 6 shards of 2; Table 1 over 3 splits x 2 networks; the 2 retrained networks;
# the baseline, vision and tactile + vision schemes; the figures).
KILLS = (
    ("collect", "collect/shard-000003.h5"),
    ("table1", "table1/split-1/tactile_vision/checkpoint.safetensors"),
    ("train", "train/vision/checkpoint.safetensors"),
    ("table2", "table2/vision/evaluation.json"),
    ("figures", "figures/chronology.png"),
)


def _records(out: Path) -> dict:
    records = {}
    for stage in STAGES:
        path = out / stage / "stage.json"
        records[stage] = json.loads(path.read_text()) if path.is_file() else None
    return records


@pytest.mark.slow
def test_the_smoke_study_killed_inside_every_stage_resumes_to_the_uninterrupted_result(tmp_path):
    out = tmp_path / "study"
    command = [sys.executable, "-m", "drake_grasp.cli", "study", "--scale", "smoke", "--out", str(out),
               "--no-progress", "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    logs = []
    for position, (stage, target) in enumerate(KILLS):
        # A session of its own: the hook kills the study's process group, never pytest's.
        run = subprocess.run(command, env={**env, KILL_AT: target}, cwd=tmp_path, capture_output=True, text=True,
                             start_new_session=True, timeout=600)
        logs.append(run.stdout + run.stderr)
        assert run.returncode == -signal.SIGKILL, f"not killed in {stage}:\n{logs[-1][-3000:]}"
        records = _records(out)
        assert all(records[s]["finished"] for s in STAGES[:position]), f"killed before {stage}"
        assert records[stage] is not None and not records[stage]["finished"], f"not killed inside {stage}"
        assert (out / LOCK).is_file()  # the killed run's lock, left behind
    final = subprocess.run(command, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert final.returncode == 0, final.stdout[-3000:] + final.stderr[-3000:]
    assert "was locked by a run that is gone" in final.stderr  # the stale lock, taken over

    problem = unmeasured_digest(study_digest(out), ROOT / "tests" / "golden" / "smoke_digest.json")
    assert problem is None, problem
    assert all(record["finished"] for record in _records(out).values())
    assert (out / "report.md").is_file() and "| Tactile + vision |" in (out / "report.md").read_text()
    assert not list(out.rglob(PARTIAL_PATTERN)) and not list(out.rglob(LOCK))  # nothing half-written left
