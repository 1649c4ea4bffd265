"""Every writer of an output folder takes its lock, as `collect` does (drake_grasp/locking.py):
`dataset export`, `dataset import-real` and `render` (of a trial or a probe) into a folder another run is writing
are refused with one line naming that run, and what the folder held is left as it was."""

import subprocess
import sys

import numpy as np
import pytest

from drake_grasp.cli import main
from drake_grasp.dataset import deepdish_layout
from drake_grasp.locking import LOCK
from training.synthetic import write_synthetic_dataset

# Another run that holds the folder: it takes the lock under the given command's name and waits.
HOLD = ("import sys, time; from drake_grasp.locking import output_lock\n"
        "with output_lock(sys.argv[1], sys.argv[2]):\n    print('held', flush=True); time.sleep(60)\n")


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=3, objects=1, seed=2,
                                   rgb_shape=(18, 32), depth_shape=(12, 16), gelsight_shape=(12, 16),
                                   trials_per_shard=3, invalid_fraction=0.0)


def _real_file(path):
    """A file of the paper's real dataset (its deepdish layout) of one small trial."""
    trial = {"object_name": "mug", "is_gripping": True}
    for moment in ("before", "during", "after"):
        for sensor in ("kinectA_rgb", "gelsightA", "gelsightB"):
            trial[f"{sensor}_{moment}"] = np.full((12, 16, 3), 100, np.uint8)
    return deepdish_layout.write_list(path, [trial])


def _contents(folder) -> dict:
    """{relative path: bytes} of every file under `folder`."""
    return {str(path.relative_to(folder)): path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file()}


def _commands(data_dir, real_file, out):
    return {
        "dataset export": ["dataset", "export", str(data_dir), "--format", "npz", "--out", str(out), "--no-progress"],
        "dataset import-real": ["dataset", "import-real", str(real_file), "--out", str(out), "--no-progress"],
        "render": ["render", "--trial", f"{data_dir}:1", "--out", str(out)],
        "render --probe": ["render", "--probe", "sphere", "--size", "16x16", "--out", str(out)],
    }


@pytest.mark.parametrize("command", ["dataset export", "dataset import-real", "render", "render --probe"])
def test_a_second_writer_into_a_folder_being_written_is_refused_and_nothing_is_lost(
        command, data_dir, tmp_path, capsys):
    out = tmp_path / "out"
    argv = _commands(data_dir, _real_file(tmp_path / "calandra_corl2017_000.h5"), out)[command]
    assert main(argv) == 0  # the first run's output, and its lock given back
    assert not (out / LOCK).exists()
    before = _contents(out)
    capsys.readouterr()
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out), command], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(argv) == 2
        error = capsys.readouterr().err
        assert error.count("\n") == 1, error
        assert f"is in use by another drake-grasp run ({command}, PID {holder.pid} on " in error
        assert "another --out" in error
        assert {path: data for path, data in _contents(out).items() if path != LOCK} == before
    finally:
        holder.kill()
        holder.wait()
