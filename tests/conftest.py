from pathlib import Path

import pytest

SCENARIOS_DIR = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    """Generated files go to a temporary cache, never the user's ~/.cache/drake_grasp."""
    mp = pytest.MonkeyPatch()
    mp.setenv("DRAKE_GRASP_CACHE", str(tmp_path_factory.mktemp("drake_grasp_cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def fast_scenario_file() -> Path:
    """scenarios/fast_test.yaml: the real procedure and physics with small images and a short
    hold, so a simulated trial takes about a second. Pass it where a command takes --scenario."""
    return SCENARIOS_DIR / "fast_test.yaml"


@pytest.fixture(scope="session")
def fast_scenario_yaml(fast_scenario_file) -> str:
    """The fast test scenario's YAML text: for plans that carry their scenario (`scenario_yaml=`)
    and for `load_scenario(data=...)`."""
    return fast_scenario_file.read_text()


@pytest.fixture
def rigid_fast_scenario(fast_scenario_yaml):
    """The fast scenario holding a rigid training object that fits the gripper (a fresh Scenario
    per test: tests may change it)."""
    import dataclasses as dc

    from drake_grasp.objects import catalog
    from drake_grasp.scenario import load_scenario

    scenario = load_scenario(data=fast_scenario_yaml)
    rigid = next(info.id for info in catalog() if info.split == "train" and not info.compliant and info.fits_gripper)
    scenario.object = dc.replace(scenario.object, catalog_id=rigid, file="")
    return scenario


@pytest.fixture(scope="session")
def tiny_tactile_vision_run(tmp_path_factory):
    """(data, run): a tactile + vision network trained for one epoch on synthetic data of the fast
    scenario's image sizes, for the tests that put a real model in the loop."""
    from training.config import load_config
    from training.synthetic import write_synthetic_dataset
    from training.train import train

    data = write_synthetic_dataset(tmp_path_factory.mktemp("data"), trials=16, objects=4, seed=2,
                                   rgb_shape=(36, 64), depth_shape=(53, 64), gelsight_shape=(48, 64))
    run = tmp_path_factory.mktemp("run")
    train(data_dir=data, variant="tactile_vision", out_dir=run, config=load_config("tiny", ["train.epochs=1"]),
          progress=False)
    return data, run
