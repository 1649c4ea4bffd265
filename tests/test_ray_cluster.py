"""The Ray backend on a cluster of several nodes started on this machine (ray.cluster_utils.Cluster:
a head without CPUs, so every task runs on one of two worker nodes of one CPU each), joined with
--ray-address as a real cluster is: the same dataset and the same Table 2 trials as the local
backend, no worker writing into the driver's folders, a GelSight sensor file that only the
driver has, and a worker killed mid-shard retried without a duplicate.

The worker nodes see the filesystem through a guard (a sitecustomize.py on their PYTHONPATH, read
by every Python process they start): any attempt of theirs to create, open for writing, rename or
remove a file under the driver's output folder raises, so a task that wrote its results where the
driver keeps them (as the shards once were) fails the test instead of passing on a shared disk.
The guard also refuses them any opening of a file in the driver's private folder, even to read:
what the driver keeps there (a sensor file) lies on its disk only, as on a cluster.
"""

import functools
import json
import os
import textwrap
from pathlib import Path

import h5py
import pytest

ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402 (only where Ray is installed)

# torch and torchvision before the first camera render in this process (the local runs render
# here): importing them after it crashed the process (training/scorer.py).
import training.scorer  # noqa: E402, F401, I001
from drake_grasp import storage  # noqa: E402
from drake_grasp.cli import main  # noqa: E402
from drake_grasp.collection.runner import CollectionPlan, collect  # noqa: E402
from drake_grasp.dataset import Dataset  # noqa: E402
from drake_grasp.dataset.schema import read_manifest, shard_sensor_models  # noqa: E402
from drake_grasp.objects import catalog  # noqa: E402
from drake_grasp.pool import CRASH_ONCE, Backend, run_tasks  # noqa: E402
from drake_grasp.scenario import Scenario, load_scenario  # noqa: E402
from drake_grasp.sensor_models import gelsight_sensor_version  # noqa: E402
from studies.reproduction.digest import collection_digest, table2_digest  # noqa: E402

SENSOR_FILES = Path(__file__).resolve().parents[1] / "drake_grasp" / "gelsight" / "sensors"
FORBIDDEN = "DRAKE_GRASP_TEST_DRIVER_FOLDER"
PRIVATE = "DRAKE_GRASP_TEST_DRIVER_PRIVATE"
GUARD = f'''
import os
import sys

_FOLDER = os.path.realpath(os.environ["{FORBIDDEN}"])
_PRIVATE = os.path.realpath(os.environ["{PRIVATE}"])
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC


def _inside(path, folder=_FOLDER):
    if isinstance(path, int):
        return False  # a file descriptor: its opening was checked
    path = os.path.realpath(os.fsdecode(path))
    return path == folder or path.startswith(folder + os.sep)


def _guard(event, args):
    if event == "open":
        path, mode, flags = args
        if path is not None and _inside(path, _PRIVATE):
            raise PermissionError(f"test guard: a Ray worker ({{os.getpid()}}) opened the driver's private file "
                                  f"{{path}}")
        writing = (isinstance(mode, str) and any(c in mode for c in "wax+")) or bool((flags or 0) & _WRITE_FLAGS)
        paths = [path] if writing else []
    elif event in ("os.rename", "os.link", "os.symlink"):
        paths = args[:2]
    elif event in ("os.mkdir", "os.remove", "os.rmdir", "os.truncate", "os.chmod", "os.utime"):
        paths = args[:1]
    else:
        return
    for path in paths:
        if path is not None and _inside(path):
            raise PermissionError(f"test guard: a Ray worker ({{os.getpid()}}) wrote into the driver's folder: "
                                  f"{{event}} {{path}}")


sys.addaudithook(_guard)
'''


def _rigid_objects(count):
    return tuple(info.id for info in catalog()
                 if info.split == "train" and not info.compliant and info.fits_gripper)[:count]


@pytest.fixture(scope="module")
def driver_folder(tmp_path_factory):
    """Every folder the driver writes in these tests lies in here; the workers may not write in it."""
    return tmp_path_factory.mktemp("driver")


@pytest.fixture(scope="module")
def private_folder(tmp_path_factory):
    """What only the driver's disk holds: the workers may not even read in it."""
    return tmp_path_factory.mktemp("driver_private")


@pytest.fixture(scope="module")
def crash_folder(tmp_path_factory):
    """The CRASH_ONCE marker folder, disarmed (its one crash already claimed) until a test arms it."""
    folder = tmp_path_factory.mktemp("crash")
    (folder / "crashed").touch()
    return folder


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, driver_folder, private_folder, crash_folder):
    hooks = tmp_path_factory.mktemp("worker_hooks")
    (hooks / "sitecustomize.py").write_text(textwrap.dedent(GUARD))
    env = {"PYTHONPATH": os.pathsep.join([str(hooks), os.environ.get("PYTHONPATH", "")]),
           FORBIDDEN: str(driver_folder), PRIVATE: str(private_folder), CRASH_ONCE: str(crash_folder)}
    if ray.is_initialized():
        ray.shutdown()
    nodes = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "object_store_memory": 100 << 20})
    try:
        for _ in range(2):
            nodes.add_node(num_cpus=1, object_store_memory=100 << 20, env_vars=env)
        nodes.wait_for_nodes()
        yield nodes
    finally:
        ray.shutdown()
        nodes.shutdown()


@pytest.fixture(scope="module")
def plan(fast_scenario_yaml):
    return CollectionPlan(object_ids=_rigid_objects(2), trials=4, seed=11, shard_size=2,
                          scenario_yaml=fast_scenario_yaml)


@pytest.fixture(scope="module")
def local_dataset(tmp_path_factory, plan):
    out = tmp_path_factory.mktemp("local")
    collect(out, plan, workers=1, progress=False)
    return out


def _collect_command(plan, out, fast_scenario_file, address):
    return ["collect", "--objects", ",".join(plan.object_ids), "--trials", str(plan.trials), "--seed",
            str(plan.seed), "--shard-size", str(plan.shard_size), "--scenario", str(fast_scenario_file),
            "--out", str(out), "--no-progress", "--backend", "ray", "--ray-address", address]


def test_the_guard_stops_a_worker_writing_into_the_drivers_folder(cluster, driver_folder, private_folder):
    target = driver_folder / "guard-check" / "written-by-a-worker.txt"
    write = functools.partial(storage.write_text, text="a worker's result")
    with pytest.raises(Exception, match="test guard: a Ray worker"):
        list(run_tasks(write, [str(target)], workers=1, backend=Backend("ray", cluster.address)))
    assert not target.exists()
    secret = private_folder / "guard-check.txt"
    secret.write_text("the driver's own")
    with pytest.raises(Exception, match="test guard: a Ray worker .* opened the driver's private file"):
        list(run_tasks(Path.read_text, [secret], workers=1, backend=Backend("ray", cluster.address)))
    assert ray.cluster_resources().get("CPU") == 2  # two worker nodes joined through the address


def test_a_collection_on_the_cluster_is_the_local_one_and_only_the_driver_writes_it(
        cluster, plan, local_dataset, driver_folder, fast_scenario_file, capsys):
    out = driver_folder / "ray-collect"
    assert main(_collect_command(plan, out, fast_scenario_file, cluster.address)) == 0
    assert collection_digest(out) == collection_digest(local_dataset)
    Dataset(out, verify=True)  # every shard's SHA-256 as the manifest lists it
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "manifest.json", "shard-000000.h5", "shard-000001.h5"]
    assert "retried" not in capsys.readouterr().out
    # Resume and verification as with the local backend: a damaged shard is simulated again.
    shard = out / "shard-000001.h5"
    shard.write_bytes(shard.read_bytes()[: shard.stat().st_size // 2])
    assert main(_collect_command(plan, out, fast_scenario_file, cluster.address)) == 0
    assert "shard-000001.h5: shard corrupted or truncated" in capsys.readouterr().out
    assert collection_digest(out) == collection_digest(local_dataset)


def test_a_sensor_file_only_the_driver_has_travels_to_the_workers_by_content(
        cluster, driver_folder, private_folder, fast_scenario_yaml):
    from pydrake.common.yaml import yaml_dump_typed

    sensor = private_folder / "my-gelsight.yaml"  # a calibrated sensor (drake-grasp gelsight calibrate --out FILE)
    sensor.write_bytes((SENSOR_FILES / "taxim_ball_4mm.yaml").read_bytes())
    scenario = load_scenario(data=fast_scenario_yaml)
    for gel in scenario.gelsights.values():
        gel.sensor = str(sensor)
    plan = CollectionPlan(object_ids=_rigid_objects(1), trials=2, seed=11, shard_size=1,
                          scenario_yaml=yaml_dump_typed(scenario, schema=Scenario))
    local, on_ray = driver_folder / "sensor-local", driver_folder / "sensor-ray"
    collect(local, plan, workers=1, progress=False)
    collect(on_ray, plan, backend=Backend("ray", cluster.address), progress=False)  # the guard: no worker reads it
    assert collection_digest(on_ray) == collection_digest(local)
    recorded = read_manifest(on_ray)["shards"]
    for entry in recorded.values():  # "file:<its SHA-256 prefix>", as the driver's own shards say
        with h5py.File(on_ray / entry["file"], "r") as f:
            assert shard_sensor_models(f)["gelsight_optics"] == gelsight_sensor_version(str(sensor))
    assert read_manifest(on_ray)["scenario_yaml"] == plan.scenario_yaml  # the path, for replay on this machine


def test_a_worker_killed_mid_shard_is_retried_and_its_shard_kept_once(
        cluster, plan, local_dataset, driver_folder, crash_folder, fast_scenario_file, capsys):
    (crash_folder / "crashed").unlink()  # arm: the first task to report a trial kills its worker
    out = driver_folder / "ray-crash"
    assert main(_collect_command(plan, out, fast_scenario_file, cluster.address)) == 0
    assert (crash_folder / "crashed").is_file(), "no worker crashed: the test tested nothing"
    printed = capsys.readouterr().out
    manifest = read_manifest(out)
    retried = [entry for entry in manifest["shards"].values() if entry.get("attempts", 1) > 1]
    assert len(retried) == 1 and retried[0]["attempts"] == 2
    assert f"retried after a worker or node died (each kept once): {retried[0]['file']}" in printed
    assert list(Dataset(out).column("trial_index")) == [0, 1, 2, 3]  # complete, nothing twice
    assert collection_digest(out) == collection_digest(local_dataset)


def test_table2_on_the_cluster_gives_the_local_trials(cluster, tiny_tactile_vision_run, driver_folder,
                                                      fast_scenario_file):
    _, tiny_model = tiny_tactile_vision_run
    common = ["table2", "--models", str(tiny_model), "--objects", _rigid_objects(1)[0], "--trials-per-object", "2",
              "--max-attempts", "2", "--threshold", "0.5", "--seed", "4", "--scenario", str(fast_scenario_file),
              "--no-progress"]
    local, on_ray = driver_folder / "table2-local", driver_folder / "table2-ray"
    assert main(common + ["--out", str(local), "--workers", "1"]) == 0
    assert main(common + ["--out", str(on_ray), "--backend", "ray", "--ray-address", cluster.address]) == 0
    assert table2_digest(on_ray) == table2_digest(local)
    rows = json.loads((on_ray / "table2.json").read_text())["rows"]
    assert [row["label"] for row in rows] == ["Data collection", "Tactile + vision"]
    assert all(row["retried_tasks"] == [] for row in rows)
    # The model's scores came from its checkpoint's bytes sent to the workers.
    outcomes = [json.loads(line) for line in (on_ray / "tactile_vision" / "trials.jsonl").read_text().splitlines()]
    assert all(0.0 <= score <= 1.0 for o in outcomes for score in o["scores"]) and outcomes


def test_table2_with_a_sensor_file_only_the_driver_has_gives_the_local_trials(
        cluster, tiny_tactile_vision_run, driver_folder, private_folder, fast_scenario_yaml):
    from pydrake.common.yaml import yaml_dump_typed

    sensor = private_folder / "table2-gelsight.yaml"
    sensor.write_bytes((SENSOR_FILES / "taxim_ball_4mm.yaml").read_bytes())
    scenario = load_scenario(data=fast_scenario_yaml)
    for gel in scenario.gelsights.values():
        gel.sensor = str(sensor)
    scenario_file = driver_folder / "table2-sensor-scenario.yaml"
    scenario_file.write_text(yaml_dump_typed(scenario, schema=Scenario))
    _, tiny_model = tiny_tactile_vision_run  # trained on the hand-set sensor's images: mixed on purpose
    common = ["table2", "--models", str(tiny_model), "--objects", _rigid_objects(1)[0], "--trials-per-object", "1",
              "--max-attempts", "2", "--threshold", "0.5", "--seed", "4", "--scenario", str(scenario_file),
              "--allow-mixed-sensors", "--no-progress"]
    local, on_ray = driver_folder / "table2-sensor-local", driver_folder / "table2-sensor-ray"
    assert main(common + ["--out", str(local), "--workers", "1"]) == 0
    # The guard: a worker that opened the sensor file at its path would fail the evaluation.
    assert main(common + ["--out", str(on_ray), "--backend", "ray", "--ray-address", cluster.address]) == 0
    assert table2_digest(on_ray) == table2_digest(local)


def test_table1_on_the_cluster_trains_each_run_on_a_node_and_gives_the_local_table(cluster, driver_folder, capsys):
    from training.synthetic import write_synthetic_dataset

    data = write_synthetic_dataset(driver_folder / "synthetic", trials=40, objects=8, seed=5, rgb_shape=(36, 64),
                                   depth_shape=(27, 32), gelsight_shape=(48, 64), trials_per_shard=10,
                                   invalid_fraction=0.0)
    common = ["table1", "--data", str(data), "--config", "tiny", "--set", "train.epochs=1", "--set",
              "evaluate.splits=2", "--set", "evaluate.jobs=1", "--models", "tactile_left"]
    local, on_ray = driver_folder / "table1-local", driver_folder / "table1-ray"
    assert main(common + ["--out", str(local), "--quiet"]) == 0
    capsys.readouterr()
    assert main(common + ["--out", str(on_ray), "--backend", "ray", "--ray-address", cluster.address]) == 0
    nodes = {line.split("trained on node ")[1].split(",")[0] for line in capsys.readouterr().out.splitlines()
             if "trained on node " in line}
    assert len(nodes) == 2  # the two splits' runs at once, one on each of the two one-CPU nodes
    tables = [json.loads((folder / "table1.json").read_text()) for folder in (local, on_ray)]
    assert [row["accuracy_per_split"] for row in tables[1]["rows"]] == [row["accuracy_per_split"]
                                                                         for row in tables[0]["rows"]]
    for split in (0, 1):  # the same weights: the same fitted temperature, to the last bit
        runs = [json.loads((folder / f"split-{split}" / "tactile_left" / "metrics.json").read_text())
                for folder in (local, on_ray)]
        assert runs[1]["temperature"] == runs[0]["temperature"]
        assert (on_ray / f"split-{split}" / "tactile_left" / "checkpoint.safetensors").is_file()


def test_an_address_without_the_ray_backend_is_refused():
    with pytest.raises(ValueError, match="needs --backend ray"):
        Backend("local", "127.0.0.1:6379")
