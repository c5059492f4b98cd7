"""docs/parameters.md is the output of scripts/gen_parameters_doc.py, so the page cannot drift from the schemas.

The page documents the three parameter files (shared, MAVLink bridge, PX4 SITL), whose schemas live in
three packages: the test lives here, in the package above them all."""
import importlib.util
import re
from pathlib import Path

import pytest
import yaml

from fpr_bringup.mavlink.parameters import BRIDGE_SCHEMA, VEHICLE_SCHEMA
from fpr_control.common.parameter_spec import flatten
from fpr_control.common.parameters import PARAMETER_SCHEMA, PLANT_OVERRIDE_KEYS, TUNABLE_KEYS, RobotParameters
from fpr_sim.px4.hil_config import PX4_SITL_SCHEMA

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "parameters.md"
SHARED, BRIDGE, PX4_SITL = "## The shared parameters", "## The MAVLink bridge", "## PX4 in the loop"


@pytest.fixture(scope="module")
def generator():
    spec = importlib.util.spec_from_file_location("gen_parameters_doc", ROOT / "scripts" / "gen_parameters_doc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rows(text: str, section: str) -> dict[str, list[str]]:
    """key -> the cells of its row, from the table of the section whose heading starts with `section`
    (cells split on unescaped |)."""
    rows, inside = {}, False
    for line in text.splitlines():
        if line.startswith("## "):
            inside = line.startswith(section)
        elif inside and line.startswith("| `"):
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]
            rows[cells[0].strip("`")] = cells
    return rows


def test_the_committed_page_is_the_generators_output(generator):
    assert PAGE.is_file(), f"docs/parameters.md is missing; generate it: {generator.REGENERATE}"
    assert PAGE.read_text() == generator.render(), (
        "docs/parameters.md differs from the parameter schemas; regenerate it: "
        f"{generator.REGENERATE}")


def test_every_key_has_one_row_with_its_default_and_flags(generator):
    rows = _rows(generator.render(), SHARED)
    assert list(rows) == list(PARAMETER_SCHEMA)
    defaults = RobotParameters().to_flat()
    for name, cells in rows.items():
        key, default, accepted, unit, live, plant, description = cells
        value = defaults[name]
        if isinstance(value, list):
            assert default == str([float(v) for v in value])
        elif isinstance(value, int) and not isinstance(value, bool):
            assert default == repr(value)   # an integer (geometry.drone_count)
        elif isinstance(value, float):
            assert default == repr(value)
        else:  # a flag or a word, should the schema gain one
            assert default == str(value)
        assert accepted == PARAMETER_SCHEMA[name].accepted()
        assert live == ("yes" if name in TUNABLE_KEYS else "no")
        assert plant == ("yes" if name in PLANT_OVERRIDE_KEYS else "no")
        assert description == PARAMETER_SCHEMA[name].description


@pytest.mark.parametrize("name, unit", [
    ("platform.inertia", "kg m^2"), ("control.kp", "1/s^2"), ("control.observer_limit", "m/s^2 or rad/s^2"),
    ("control.rate_hz", "Hz"), ("control.singularity_threshold", ""),
    # the unit, not a later remark in parentheses ("(the paper's controller)")
    ("control.observer_gain", "1/s"),
])
def test_the_unit_column(generator, name, unit):
    # A `unit` field in the schema, should it come, wins over the description's parentheses.
    expected = getattr(PARAMETER_SCHEMA[name], "unit", None) or unit
    assert _rows(generator.render(), SHARED)[name][3] == expected


def test_every_key_of_the_bridge_has_one_row_with_its_default_and_range(generator):
    rows = _rows(generator.render(), BRIDGE)
    schema = {**BRIDGE_SCHEMA, **{f"vehicleN.{key}": spec for key, spec in VEHICLE_SCHEMA.items()}}
    assert list(rows) == list(schema)
    for name, (key, default, accepted, unit, description) in rows.items():
        spec = schema[name]
        assert default == ("none" if spec.default is None else generator.value_text(spec.default))
        assert accepted == spec.accepted() and description == spec.description
    assert rows["vehicle_count"][1] == "3" and rows["configure_streams"][1] == "true"
    assert rows["setpoint_rate_hz"][1:4] == ["50.0", "a number in [5.0, 250.0]", "Hz"]


def test_every_key_of_the_px4_sitl_file_has_one_row_with_its_shipped_value_and_range(generator):
    rows = _rows(generator.render(), PX4_SITL)
    assert list(rows) == list(PX4_SITL_SCHEMA)
    shipped = flatten(yaml.safe_load(generator.PX4_SITL_FILE.read_text())["px4_sitl"])
    for name, (key, value, accepted, unit, description) in rows.items():
        assert value == generator.value_text(shipped[name])
        assert accepted == PX4_SITL_SCHEMA[name].accepted() and description == PX4_SITL_SCHEMA[name].description
    assert rows["link.base_port"][1:4] == ["4560", "an integer in [1024, 65532]", ""]
    assert rows["rotor.arm_length"][3] == "m" and rows["sensors.baro_noise"][3] == "Pa"


def test_main_prints_the_page(generator, capsys):
    assert generator.main() == 0
    assert capsys.readouterr().out == generator.render()
