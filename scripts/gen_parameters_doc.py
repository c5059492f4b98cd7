"""Print docs/parameters.md, the table of the shared parameters, from fpr_control.parameters (no ROS needed).

Regenerate after any change of the schema:

    source scripts/env.sh && python scripts/gen_parameters_doc.py > docs/parameters.md

fpr_control/test/test_parameters_doc.py fails while the committed page differs from this output.
The schema's fields are read by name with fallbacks, so a field added to `ParameterSpec` does
not break the page, and one it names (`unit`) is used when it appears.
"""
from __future__ import annotations

import math
import re
import sys

from fpr_control import parameters

REGENERATE = "source scripts/env.sh && python scripts/gen_parameters_doc.py > docs/parameters.md"

# A unit as the schema's descriptions write it in parentheses: "(kg m^2)", "(m/s^2 or rad/s^2)", "(1/s)".
_UNIT_WORD = r"(?:1|m|s|kg|N|rad|Hz)(?:\^-?\d+)?(?:/(?:m|s|kg|rad)(?:\^-?\d+)?)*"
_UNIT = re.compile(rf"\(({_UNIT_WORD}(?: (?:or )?{_UNIT_WORD})*)\)")


def unit_of(spec) -> str:
    """The spec's `unit` field if it has one, else the last unit written in its description ('' if none)."""
    unit = getattr(spec, "unit", None)
    if unit:
        return str(unit)
    found = _UNIT.findall(getattr(spec, "description", ""))
    return found[-1] if found else ""


def accepted_of(spec) -> str:
    """What the loader accepts, in the words of its own refusals (`ParameterSpec.accepted`)."""
    accepted = getattr(spec, "accepted", None)
    if callable(accepted):
        return accepted()
    low, high = getattr(spec, "low", -math.inf), getattr(spec, "high", math.inf)
    left = "[" if getattr(spec, "low_inclusive", True) else "("
    return f"{left}{low}, {high}]"


def value_text(value) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def cell(text: str) -> str:
    """Text safe inside a Markdown table cell (the descriptions write |det A| and |q_i|)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def render() -> str:
    """The whole page, ending with a newline."""
    schema = parameters.PARAMETER_SCHEMA
    defaults = parameters.RobotParameters().to_flat()
    plant_keys = set(getattr(parameters, "PLANT_OVERRIDE_KEYS", ()))
    lines = [
        "# Parameters",
        "",
        "<!-- Generated from fpr_control.parameters.PARAMETER_SCHEMA; do not edit by hand. -->",
        f"Generated from `fpr_control.parameters.PARAMETER_SCHEMA` by `{REGENERATE}`; "
        "`fpr_control/test/test_parameters_doc.py` fails when this page and the schema differ.",
        "",
        "These are the shared parameters: every key is required in the `/**: ros__parameters:` block of "
        "the parameter file (`fpr_bringup/config/params.yaml`, which every node and in-process tool reads). "
        "A value outside its range, of the wrong type, a missing key or an unknown one (a typo) is refused "
        "in one line naming the key. *Default* is `RobotParameters()`, the paper's Table I and section V "
        "with the suite's additions, and the value the shipped file holds. *Live* keys may be set on a "
        "running controller node (a ROS parameter set, `ros2 param set` on a full ROS install); setting any "
        "other key there is refused (the model does not change while the controllers run). *Plant* keys "
        "may be replaced for the plant alone by a plant override file (`--plant-params`), the true world "
        "apart from the controllers' model.",
        "",
        "Not in this table: each node's own parameters (e.g. the simulator's `lockstep` and `command_timeout_s`), "
        "which the node declares with a description and range (`ros2 param describe` on a full ROS "
        "install), and the MAVLink bridge's, declared by `fpr_bringup/fpr_bringup/mavlink/parameters.py` and "
        "described in [px4.md](px4.md).",
        "",
        "| key | default | accepted | unit | live | plant | description |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, spec in schema.items():
        row = [f"`{name}`", value_text(defaults.get(name, "")), accepted_of(spec), unit_of(spec),
               "yes" if getattr(spec, "tunable", False) else "no", "yes" if name in plant_keys else "no",
               getattr(spec, "description", "")]
        lines.append("| " + " | ".join(cell(text) for text in row) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    sys.stdout.write(render())
    return 0


if __name__ == "__main__":
    sys.exit(main())
