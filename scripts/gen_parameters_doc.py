"""Print docs/parameters.md, the tables of the suite's three parameter files, from their schemas (no ROS needed).

Every key of the shared file (fpr_control.common.parameters.PARAMETER_SCHEMA), the MAVLink bridge's file
(fpr_bringup.mavlink.parameters) and the PX4 SITL file (fpr_sim.px4.hil_config.PX4_SITL_SCHEMA) is a
`fpr_control.common.parameter_spec.ParameterSpec`; this page is their descriptions and ranges. Regenerate after
any change of a schema (or of the shipped px4_sitl.yaml, whose values the page lists):

    source scripts/env.sh && python scripts/gen_parameters_doc.py > docs/parameters.md

fpr_bringup/test/test_parameters_doc.py fails while the committed page differs from this output.
A `unit` field, should `ParameterSpec` gain one, is used when it appears; until then the unit is the
last one the description writes in parentheses.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

import yaml

from fpr_bringup.mavlink import parameters as bridge
from fpr_control.common import parameters
from fpr_control.common.parameter_spec import flatten
from fpr_sim.px4 import hil_config

REGENERATE = "source scripts/env.sh && python scripts/gen_parameters_doc.py > docs/parameters.md"
PX4_SITL_FILE = Path(__file__).resolve().parents[1] / "fpr_sim" / "config" / "px4_sitl.yaml"

# A unit as the schemas' descriptions write it, in parentheses or opening them before a remark: "(kg m^2)",
# "(m/s^2 or rad/s^2)", "(1/s)", "(Hz; PX4 needs more than 2 Hz)", "(N, at most the full throttle)".
_UNIT_WORD = r"(?:1|m|s|ms|kg|N|rad|Hz|Pa|deg|gauss)(?:\^-?\d+)?(?:/(?:m|s|kg|rad)(?:\^-?\d+)?)*"
_UNIT = re.compile(rf"\(({_UNIT_WORD}(?: (?:or )?{_UNIT_WORD})*)(?:\)|[;,] )")


def unit_of(spec) -> str:
    """The spec's `unit` field if it has one, else the last unit written in its description ('' if none)."""
    unit = getattr(spec, "unit", None)
    if unit:
        return str(unit)
    found = _UNIT.findall(getattr(spec, "description", ""))
    return found[-1] if found else ""


def value_text(value) -> str:
    """A value as its YAML file writes it: a number as Python prints it, true or false, '' for an empty string."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value or "''"
    return repr(value)


def cell(text: str) -> str:
    """Text safe inside a Markdown table cell (the descriptions write |det A| and |q_i|)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table: the header, its rule, one line per row."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(cell(text) for text in row) + " |" for row in rows]


def shared_section() -> list[str]:
    defaults = parameters.RobotParameters().to_flat()
    rows = [[f"`{name}`", value_text(defaults[name]), spec.accepted(), unit_of(spec),
             "yes" if spec.tunable else "no", "yes" if name in parameters.PLANT_OVERRIDE_KEYS else "no",
             spec.description] for name, spec in parameters.PARAMETER_SCHEMA.items()]
    return [
        "## The shared parameters: `fpr_control/config/params.yaml`",
        "",
        "Schema: `fpr_control.common.parameters.PARAMETER_SCHEMA`. Every key is required in the "
        "`/**: ros__parameters:` "
        "block of the parameter file, which every node and in-process tool reads. *Default* is "
        "`RobotParameters()`, the paper's Table I and section V with the suite's additions, and the value the "
        "shipped file holds. *Live* keys may be set on a running controller node (a ROS parameter set, "
        "`ros2 param set` on a full ROS install); setting any other key there is refused (the model does not "
        "change while the controllers run). *Plant* keys may be replaced for the plant alone by a plant "
        "override file (`--plant-params`), the true world apart from the controllers' model; a controller "
        "holds its own belief of such a quantity as a key of its own (`control.drag_model`, "
        "`control.joint_offset_model`), never the world's.",
        "",
        *table(["key", "default", "accepted", "unit", "live", "plant", "description"], rows),
    ]


def bridge_section() -> list[str]:
    keys = [*((key, spec) for key, spec in bridge.BRIDGE_SCHEMA.items()),
            *((f"vehicleN.{key}", spec) for key, spec in bridge.VEHICLE_SCHEMA.items())]
    rows = [[f"`{key}`", "none" if spec.default is None else value_text(spec.default), spec.accepted(),
             unit_of(spec), spec.description] for key, spec in keys]
    return [
        "## The MAVLink bridge: `fpr_bringup/config/mavlink_bridge.yaml`",
        "",
        "Schema: `fpr_bringup.mavlink.parameters` (`BRIDGE_SCHEMA`, `VEHICLE_SCHEMA` under `vehicleN.` for "
        "N = 1..`vehicle_count`). The `/**: ros__parameters:` block of the bridge's own file "
        "(`fpr-mavlink-bridge --help` lists the same; PX4 set-up in [px4.md](px4.md)). *Default* is the value "
        "a key takes when the file leaves it out (*none*: see the description; a thrust model is required).",
        "",
        *table(["key", "default", "accepted", "unit", "description"], rows),
    ]


def px4_sitl_section() -> list[str]:
    shipped = flatten(yaml.safe_load(PX4_SITL_FILE.read_text())[hil_config.BLOCK])
    rows = [[f"`{name}`", value_text(shipped[name]), spec.accepted(), unit_of(spec), spec.description]
            for name, spec in hil_config.PX4_SITL_SCHEMA.items()]
    return [
        "## PX4 in the loop: `fpr_sim/config/px4_sitl.yaml`",
        "",
        f"Schema: `fpr_sim.px4.hil_config.PX4_SITL_SCHEMA`. Every key of the `{hil_config.BLOCK}` block is required; "
        "*shipped* is the value the shipped file holds. The optional "
        f"`{hil_config.BLOCK}.{hil_config.PX4_PARAMETERS}` block (PX4 parameter `NAME: number`, set on the PX4 "
        "instances the launcher starts) holds PX4's own names: they are checked for PX4's form (upper case, at "
        "most 16 characters) and their values for being finite numbers ([px4.md](px4.md)).",
        "",
        *table(["key", "shipped", "accepted", "unit", "description"], rows),
    ]


def render() -> str:
    """The whole page, ending with a newline."""
    lines = [
        "# Parameters",
        "",
        "<!-- Generated from the parameter schemas; do not edit by hand. -->",
        f"Generated from the schemas by `{REGENERATE}`; `fpr_bringup/test/test_parameters_doc.py` fails when "
        "this page and the schemas differ.",
        "",
        "Every key of the suite's three parameter files is described, ranged and checked by one spec class, "
        "`fpr_control.common.parameter_spec.ParameterSpec`. A value outside its range, of the wrong type, a missing "
        "required key or an unknown one (a typo, named with the closest known key) is refused in one line "
        "naming the key.",
        "",
        "Not on this page: each node's own parameters (e.g. the simulator's `lockstep` and `command_timeout_s`), "
        "which the node declares with a description and range (`ros2 param describe` on a full ROS install).",
        "",
        *shared_section(),
        "",
        *bridge_section(),
        "",
        *px4_sitl_section(),
    ]
    return "\n".join(lines) + "\n"


def main() -> int:
    sys.stdout.write(render())
    return 0


if __name__ == "__main__":
    sys.exit(main())
