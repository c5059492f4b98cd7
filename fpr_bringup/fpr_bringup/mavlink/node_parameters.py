"""The bridge's parameter schema declared as read-only ROS parameters, each refused in the schema's own words."""
from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from fpr_control.common.parameter_spec import ParameterError, ParameterSpec

from .config import vehicle_default
from .parameters import BRIDGE_SCHEMA, VEHICLE_SCHEMA


def declare_spec(node: Node, name: str, spec: ParameterSpec, default):
    """Declare one read-only parameter from its spec; returns its value (None if unset). Dynamic typing, so
    that a wrong type reaches the schema's own check (`ParameterSpec.check`), which names what it accepts;
    rclpy's range check failing is refused the same way."""
    accepted = spec.accepted()
    descriptor = ParameterDescriptor(description=f"{spec.description}; {accepted}", dynamic_typing=True,
                                     read_only=True, additional_constraints=accepted)
    if spec.kind == "integer":
        descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    elif spec.kind == "number" and math.isfinite(spec.low) and math.isfinite(spec.high):
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                              to_value=float(spec.high), step=0.0)]
    try:
        parameter = node.declare_parameter(name, default, descriptor)
    except ParameterException:
        override = node._parameter_overrides.get(name)
        value = override.value if override is not None else default
        raise ParameterError(f"parameter '{name}' = {value!r} is out of range; expected {accepted}") from None
    return None if parameter.type_ is Parameter.Type.NOT_SET else parameter.value


def declare_bridge_parameters(node: Node) -> dict:
    """Declare every parameter of the schema (vehicleN.* for N = 1..vehicle_count); returns their values."""
    values = {name: declare_spec(node, name, spec, spec.default) for name, spec in BRIDGE_SCHEMA.items()}
    count = BRIDGE_SCHEMA["vehicle_count"].check("vehicle_count", values["vehicle_count"])
    for number in range(1, count + 1):
        for key, spec in VEHICLE_SCHEMA.items():
            name = f"vehicle{number}.{key}"
            values[name] = declare_spec(node, name, spec, vehicle_default(key, number))
    return values
