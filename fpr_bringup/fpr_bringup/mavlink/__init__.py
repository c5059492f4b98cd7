"""The MAVLink side of fpr: flies the suite's controllers on PX4 vehicles (see docs/px4.md).

Modules, one concern each (ROS-free except `node`, `node_parameters` and `executors`):
- `link`: the UDP link to one vehicle (connection strings, system-id filter, signing, heartbeats).
- `parameters`: the bridge's parameter schema (one `ParameterSpec` per key, the names of the YAML file).
- `config`: `BridgeConfig` and `VehicleConfig`, built and validated from that schema.
- `thrust_model`: collective thrust u1 [N] -> PX4's normalised thrust.
- `setpoints`: command validation, the SET_ATTITUDE_TARGET stream and its failsafe state machine.
- `commands`: vehicle command transactions (COMMAND_LONG, COMMAND_ACK, timeout, retry, refusal reasons).
- `message_streams`: SET_MESSAGE_INTERVAL requests (ask for the used streams, stop the others).
- `telemetry`: vehicle telemetry converted to the suite's frames (ENU world, FLU body).
- `core`: `BridgeCore`, the I/O loop tying the above together for N vehicles.
- `node_inputs`, `node_outputs`: what the node checks and counts of its input, and what it publishes when.
- `node`: the ROS 2 node `mavlink_bridge` around one `BridgeCore`, with its ROS-side helpers `node_parameters`
  (the schema as read-only ROS parameters) and `executors` (the vehicle-command services' thread pools).
The ENU/FLU <-> NED/FRD conversion is `fpr_control.interface.frames`, the one place for it.
"""
