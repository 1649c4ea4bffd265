"""A scenario as a task carries it: a worker on any node simulates it without the caller's files.

A GelSight sensor may be named (`hand-set`, `taxim-ball-4mm`: part of the install) or given as a
file (`gelsights.<name>.sensor: FILE`, `drake-grasp study --gelsight-sensor FILE`). A file lies
on the caller's disk only: a Ray node has its own disk. So the caller reads the file here, once,
and the task carries its content instead of its path:

    sent = portable(plan.scenario_yaml)      # on the caller
    load_scenario(data=sent.scenario_yaml)   # on a worker: no file is opened

- `sent.scenario_yaml` is the scenario with each file sensor replaced by the optics the file
  sets, at the scenario's image size (`GelSightConfig.resolved_optics`), under the sensor
  "hand-set", which uses its optics as given: the station builds the same gel images from it.
- `sent.sensor_models` is what the original scenario's sensors record (a file sensor's
  "file:<SHA-256 prefix>" of its content, drake_grasp/sensor_models.py), for the worker's shards:
  the portable scenario alone would record "hand-set"'s version.

A scenario of named sensors only travels as its own text. The dataset's manifest keeps the text
as given (with the file's path), so `drake-grasp replay` reads the file where it was.
"""

import dataclasses as dc

from pydrake.common.yaml import yaml_dump_typed

from drake_grasp import sensor_models
from drake_grasp.scenario import Scenario, gelsight_sensors, load_scenario

HAND_SET = "hand-set"  # the sensor that uses its scenario's optics as given (scenario.GelSightConfig)


@dc.dataclass(frozen=True)
class PortableScenario:
    """What a task carries of its scenario: the text to simulate, and the sensor-model record
    of the scenario it stands for."""

    scenario_yaml: str
    sensor_models: dict


def portable(scenario_yaml: str) -> PortableScenario:
    """The scenario of `scenario_yaml` ("" for the defaults) with every GelSight sensor file's
    content in place of its path; raises as load_scenario does (a missing file names its field)."""
    scenario = load_scenario(data=scenario_yaml) if scenario_yaml else Scenario()
    record = sensor_models.current(gelsight_sensors(scenario))
    # Every gel, enabled or not: Scenario.validate checks each one's sensor, on the worker too.
    files = [gel for gel in scenario.gelsights.values() if gel.sensor not in sensor_models.GELSIGHT_SENSORS]
    if not files:
        return PortableScenario(scenario_yaml, record)
    for gel in files:
        gel.optics, gel.sensor = gel.resolved_optics(), HAND_SET
    return PortableScenario(yaml_dump_typed(scenario, schema=Scenario), record)
