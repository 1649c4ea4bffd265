"""Bad input everywhere has a named error (issue 19): the commands' options, scenario values and
training-config overrides, one by one, then fuzzed (hypothesis) through the command line's
parsers and the scenario / config loaders: an error names what is wrong, never a traceback."""

import os
import re
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from drake_grasp.cli import main
from drake_grasp.gelsight.pad import PadSpec
from drake_grasp.objects import catalog
from drake_grasp.scenario import load_scenario
from training.config import load_config
from training.synthetic import write_synthetic_dataset


def _object() -> str:
    return next(i.id for i in catalog() if i.split == "train" and not i.compliant and i.fits_gripper)


def _one_error_line(capsys, command: str) -> str:
    error = capsys.readouterr().err
    assert error.startswith(f"drake-grasp {command}: error: ") and error.count("\n") == 1, error
    return error


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return write_synthetic_dataset(tmp_path_factory.mktemp("synthetic"), trials=8, objects=2, seed=1)


BAD_OPTIONS = [  # (arguments after the command, what the error must name)
    (["collect", "--trials", "4", "--shard-size", "0"], "--shard-size must be positive"),
    (["collect", "--trials", "4", "--workers", "0"], "--workers must be positive"),
    (["collect", "--trials", "0"], "--trials must be positive"),
    (["collect", "--trials", "4", "--seed", "-1"], "--seed must be non-negative"),
    (["evaluate", "--model", "baseline", "--threshold", "1.5"], r"--threshold must be in \[0, 1\]"),
    (["evaluate", "--model", "baseline", "--threshold", "-0.1"], r"--threshold must be in \[0, 1\]"),
    (["evaluate", "--model", "baseline", "--threshold", "nan"], r"--threshold must be in \[0, 1\]"),
    (["evaluate", "--model", "baseline", "--max-attempts", "0"], "--max-attempts must be a positive integer"),
    (["evaluate", "--model", "baseline", "--workers", "-2"], "--workers must be positive"),
    (["evaluate", "--model", "baseline", "--trials-per-object", "0"], "--trials-per-object must be positive"),
    (["evaluate", "--model", "baseline", "--device", "tpu"], "--device must be cpu, cuda"),
    (["evaluate", "--model", "baseline", "--policy", "regrasp"], "--policy regrasp needs a regrasp model"),
    (["evaluate", "--model", "baseline", "--policy", "regrasp", "--regrasps", "-1"],
     "--regrasps must be a non-negative integer"),
    (["table2", "--models", "baseline", "--proposers", "annealing"], r"--proposers: unknown \['annealing'\]"),
    (["table2", "--models", "baseline", "--threshold", "2"], r"--threshold must be in \[0, 1\]"),
    (["study", "--scale", "smoke", "--workers", "0"], "--workers must be positive"),
    (["study", "--scale", "smoke", "--redo", "everything"], "--redo must be one of collect"),
    (["study", "--scale", "smoke", "--set", "train.nope=1"], "unknown key 'train.nope'"),
    (["study", "--scale", "smoke", "--train-config", "no-such-config"], "neither a preset"),
    (["study", "--scale", "smoke", "--gelsight-sensor", "no-such-sensor"], "unknown GelSight sensor 'no-such-sensor'"),
]


@pytest.mark.parametrize(("arguments", "message"), BAD_OPTIONS, ids=[" ".join(a) for a, _ in BAD_OPTIONS])
def test_a_bad_option_is_one_line_naming_it(arguments, message, tmp_path, capsys):
    objects = [] if arguments[0] == "study" else ["--objects", _object()]
    assert main([*arguments, *objects, "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    assert re.search(message, _one_error_line(capsys, arguments[0]))


@pytest.mark.parametrize(("override", "message"), [
    ("train.epochs=0", "epochs and batch_size must be at least 1"),
    ("nope.x=1", "unknown key 'nope'"),
    ("train.lr=-1", "train.lr: must be positive"),
    ("train.lr=.nan", "train.lr: must be positive and finite"),
    ("train.lr_decay_at=2", r"lr_decay_at: a fraction of training in \[0, 1\]"),
    ("data.rgb_crop_box=5", "data.rgb_crop_box: expected a list of numbers"),
    ("data.crop_x_m=[1, 0]", "data.crop_x_m: \\[low, high\\]"),
    ("data.rgb.resize=100000", "data.rgb: need 0 < crop <= resize <= 4096"),
    ("train.batch_size=[1]", "train.batch_size: expected int"),
    ("train", "--set expects key=value"),
])
def test_a_bad_training_override_is_one_line_naming_it(override, message, data_dir, tmp_path, capsys):
    args = ["train", "--data", str(data_dir), "--model", "vision", "--out", str(tmp_path), "--config", "tiny",
            "--set", override, "--quiet"]
    assert main(args) == 2
    assert re.search(message, _one_error_line(capsys, "train"))


@pytest.mark.parametrize(("text", "message"), [
    ("cameras: {kinect_color: {width: 0}}", r"cameras.kinect_color: .*Width \(0\) should be positive"),
    ("cameras: {kinect_depth: {height: 20000}}", "cameras.kinect_depth: width and height must be at most 8192"),
    ("cameras: {kinect_depth: {z_near: 5.0}}", "cameras.kinect_depth: The depth range"),
    ("gelsights: {gelsight_left: {optics: {height_px: 4}}}", "gelsights.gelsight_left.optics: image must be 8 x 8"),
    ("plant_config: {time_step: 0.0}", "plant_config.time_step must be positive and finite"),
    ("plant_config: {time_step: .nan}", "plant_config.time_step must be a finite number"),
    ("plant_config: {time_step: fast}", "scenario data: .*time_step"),
    ("object: {mass_kg: .inf}", "object.mass_kg must be a finite number"),
    ("wsg: {default_force_n: 500}", "outside the WSG-50's settable 5.0-80.0 N"),
    ("frobnicate: 1", "frobnicate"),
])
def test_a_bad_scenario_value_is_an_error_naming_the_field(text, message, tmp_path, capsys):
    with pytest.raises(ValueError, match=message):
        load_scenario(data=text)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["collect", "--trials", "2", "--objects", _object(), "--scenario", str(path),
                 "--out", str(tmp_path / "out")]) == 2
    _one_error_line(capsys, "collect")


def test_a_gel_pad_of_impossible_size_is_an_error():
    for field in ("thickness_m", "face_length_m", "hydroelastic_modulus_pa"):
        with pytest.raises(ValueError, match=f"gel pad {field} must be positive"):
            PadSpec(**{field: 0.0})


# ---- fuzzing ------------------------------------------------------------------------------------

NUMBERS = st.one_of(st.integers(-10 ** 20, 10 ** 20), st.floats(allow_nan=True, allow_infinity=True))
WORDS = st.sampled_from(["", "-1", "0", "1", "3", "1e309", "abc", ",", "a,b", "train", "heldout", "train:0",
                         "heldout:2", "baseline", "random,cem", "cem", "cpu", "cuda", "auto", "tpu", "null", "[]",
                         "{}", "[1, 2]", "yes"])
SCALARS = st.one_of(NUMBERS.map(str), WORDS, st.text(max_size=6))


def _config_keys() -> list:
    def walk(values, prefix):
        for key, value in values.items():
            yield from walk(value, f"{prefix}{key}.") if isinstance(value, dict) else [f"{prefix}{key}"]
    return sorted(walk(load_config("tiny").to_dict(), ""))


CONFIG_KEYS = _config_keys()
OVERRIDES = st.one_of(st.tuples(st.sampled_from(CONFIG_KEYS + ["nope", "train.nope", "", "data..rgb"]), SCALARS)
                      .map("=".join), SCALARS)
# Fixed examples in CI (a run that lands must not depend on luck); new ones on every other run.
# DRAKE_GRASP_FUZZ_EXAMPLES=5000 fuzzes longer.
FUZZ = settings(max_examples=int(os.environ.get("DRAKE_GRASP_FUZZ_EXAMPLES", "120")), deadline=None,
                derandomize=bool(os.environ.get("CI")), suppress_health_check=[HealthCheck.function_scoped_fixture])


def _same_kinds(value, default, path="") -> None:
    """A loaded config holds what its defaults' types promise (numbers where numbers are)."""
    if isinstance(default, dict):
        for key in default:
            _same_kinds(value[key], default[key], f"{path}.{key}")
    elif isinstance(default, (int, float)) and not isinstance(default, bool):
        assert isinstance(value, (int, float)) and not isinstance(value, bool), (path, value)
    elif isinstance(default, list):
        assert isinstance(value, list) and all(isinstance(v, (int, float)) for v in value), (path, value)


@FUZZ
@given(overrides=st.lists(OVERRIDES, max_size=3))
def test_fuzzed_config_overrides_load_or_name_the_problem(overrides):
    try:
        config = load_config("tiny", overrides)
    except (ValueError, FileNotFoundError):
        return
    _same_kinds(config.to_dict(), load_config("tiny").to_dict())


SCENARIO_FIELDS = ["plant_config.time_step", "plant_config.discrete_contact_approximation",
                   "cameras.kinect_color.width", "cameras.kinect_color.height", "cameras.kinect_color.clipping_near",
                   "cameras.kinect_depth.z_far", "cameras.kinect_depth.rgb", "gelsights.gelsight_left.optics.height_px",
                   "gelsights.gelsight_right.optics.led_level_dn", "gelsights.gelsight_left.finger",
                   "object.mass_kg", "object.size", "object.shape", "object.friction", "object.file",
                   "wsg.default_force_n", "arm.kp", "arm.speed_fraction", "procedure.lift_m", "procedure.hold_s",
                   "seed", "nonsense.field"]
YAML_VALUES = st.one_of(NUMBERS, st.booleans(), st.none(), st.text(max_size=6), st.lists(NUMBERS, max_size=8))


def _nested(path: str, value) -> dict:
    for part in reversed(path.split(".")):
        value = {part: value}
    return value


@FUZZ
@given(changes=st.lists(st.tuples(st.sampled_from(SCENARIO_FIELDS), YAML_VALUES), min_size=1, max_size=3))
def test_fuzzed_scenario_values_load_or_name_the_field(changes):
    for path, value in changes:
        try:
            scenario = load_scenario(data=yaml.safe_dump(_nested(path, value)))
        except (ValueError, FileNotFoundError):
            continue
        assert scenario.plant_config.time_step > 0 and scenario.object.mass_kg > 0


COMMANDS = {  # each command's options, with what the fuzzer tries for them
    "collect": ["--objects", "--trials", "--workers", "--seed", "--shard-size", "--scenario", "--backend"],
    "train": ["--data", "--config", "--set", "--model", "--split", "--all-objects"],
    "table1": ["--data", "--config", "--set", "--models"],
    "evaluate": ["--model", "--proposer", "--objects", "--trials-per-object", "--workers", "--seed", "--threshold",
                 "--max-attempts", "--device", "--scenario"],
    "table2": ["--models", "--proposers", "--objects", "--threshold", "--max-attempts", "--workers", "--device"],
    "study": ["--scale", "--workers", "--redo", "--train-config", "--set", "--device", "--gelsight-sensor"],
}
FLAGS = {"--all-objects"}


def _stub_the_work(monkeypatch, seen):
    """The commands' work functions record that they were reached instead of simulating or training."""
    from drake_grasp.collection import runner as collection
    from drake_grasp.selection import runner as selection
    from drake_grasp.selection import table2
    from studies.reproduction import pipeline
    from training import table1, train

    def reached(name, result):
        def work(*args, **kwargs):
            seen.append(name)
            if name in ("table1", "table2"):  # the commands print the table they wrote
                out = Path(kwargs.get("out_dir") or args[2])
                out.mkdir(parents=True, exist_ok=True)
                (out / f"{name}.md").write_text("| table |\n")
            return result
        return work

    summary = {"name": "baseline", "successes": 0, "trials": 1, "total_success": 0.0, "mean_attempts": 1.0,
               "median_attempts": 1.0, "max_attempts_used": 1, "status_counts": {"gave_up": 0}, "wall_seconds": 1.0,
               "workers": 1, "per_object": {}}
    monkeypatch.setattr(collection, "collect", reached("collect", {"shards": {}}))
    # What train() returns has the keys the command reads (the held-out calibration trials among them).
    monkeypatch.setattr(train, "train", reached("train", {"calibration": {"trials": 0}}))
    monkeypatch.setattr(table1, "run_table1", reached("table1", {"seconds": 0.0}))
    monkeypatch.setattr(selection, "evaluate", reached("evaluate", summary))
    monkeypatch.setattr(table2, "run_table2", reached("table2", {"seconds": 0.0}))
    monkeypatch.setattr(pipeline, "run_study", reached("study", {}))


@FUZZ
@given(command=st.sampled_from(sorted(COMMANDS)), data=st.data())
def test_fuzzed_command_lines_end_in_a_result_or_one_error_line(command, data, data_dir, fast_scenario_file,
                                                                tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # any folder a run creates stays in the test's
    seen = []
    _stub_the_work(monkeypatch, seen)
    values = {"--data": st.sampled_from([str(data_dir), "missing", str(fast_scenario_file)]),
              "--scenario": st.sampled_from([str(fast_scenario_file), "missing.yaml", str(data_dir)]),
              "--config": st.sampled_from(["tiny", "cpu", "nope", str(fast_scenario_file)]),
              "--train-config": st.sampled_from(["tiny", "nope", str(fast_scenario_file)]),
              "--set": OVERRIDES, "--model": st.one_of(st.sampled_from(["baseline", "vision", str(data_dir)]), SCALARS),
              "--scale": st.sampled_from(["smoke", "small", "huge"])}
    options = data.draw(st.lists(st.sampled_from(COMMANDS[command]), max_size=6))
    argv = [command, "--out", data.draw(st.sampled_from(["out", "out/run", "."]))]
    if command == "collect":
        argv += ["--trials", data.draw(SCALARS)]
    if command in ("train", "table1"):
        argv += ["--data", str(data_dir)]
    if command in ("evaluate", "table2"):
        argv += ["--model" if command == "evaluate" else "--models", "baseline"]
    for option in options:
        argv += [option] if option in FLAGS else [option, data.draw(values.get(option, SCALARS))]
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exit_:  # argparse's own refusal: a usage line and an error line
        assert exit_.code == 2 and "error:" in capsys.readouterr().err
        event(f"{command}: refused by argparse")
        return
    event(f"{command}: {'refused' if status == 2 else 'ran'}")
    if status == 2:
        _one_error_line(capsys, command)
    else:
        assert status == 0 and seen == [command], (argv, status, seen)
