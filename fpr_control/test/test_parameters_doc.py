"""docs/parameters.md is the output of scripts/gen_parameters_doc.py, so the page cannot drift from the schema."""
import importlib.util
import re
from pathlib import Path

import pytest

from fpr_control.parameters import PARAMETER_SCHEMA, PLANT_OVERRIDE_KEYS, TUNABLE_KEYS, RobotParameters

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "parameters.md"


@pytest.fixture(scope="module")
def generator():
    spec = importlib.util.spec_from_file_location("gen_parameters_doc", ROOT / "scripts" / "gen_parameters_doc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rows(text: str) -> dict[str, list[str]]:
    """key -> the cells of its row, from the page's table (cells split on unescaped |)."""
    rows = {}
    for line in text.splitlines():
        if line.startswith("| `"):
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]
            rows[cells[0].strip("`")] = cells
    return rows


def test_the_committed_page_is_the_generators_output(generator):
    assert PAGE.is_file(), f"docs/parameters.md is missing; generate it: {generator.REGENERATE}"
    assert PAGE.read_text() == generator.render(), (
        f"docs/parameters.md differs from fpr_control.parameters.PARAMETER_SCHEMA; regenerate it: "
        f"{generator.REGENERATE}")


def test_every_key_has_one_row_with_its_default_and_flags(generator):
    rows = _rows(generator.render())
    assert list(rows) == list(PARAMETER_SCHEMA)
    defaults = RobotParameters().to_flat()
    for name, cells in rows.items():
        key, default, accepted, unit, live, plant, description = cells
        value = defaults[name]
        if isinstance(value, list):
            assert default == str([float(v) for v in value])
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            assert default == repr(float(value))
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
    assert _rows(generator.render())[name][3] == expected


def test_main_prints_the_page(generator, capsys):
    assert generator.main() == 0
    assert capsys.readouterr().out == generator.render()
