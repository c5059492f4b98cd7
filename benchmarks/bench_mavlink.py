"""Benchmark of the MAVLink bridge core: three fake PX4 vehicles, setpoints at 100 Hz; prints the bridge's idle
CPU, the achieved setpoint rate per vehicle, the latency from on_command to the packet leaving the bridge
(p50, p99) and the command age distribution the failsafe sees.

Idle CPU: with --px4-streams each fake PX4 floods its link like PX4's onboard mode (~430 messages/s);
the process CPU time of the bridge (this process, no commands yet) over --idle seconds, with the
bridge asking for the used streams only (default) or not (--no-configure-streams).

Run through `make bench`, or from the repository root with PYTHONPATH=fpr_bringup:fpr_control.
Each drone gets commands at --command-rate from one thread, as the attitude controllers would
send them. Latencies, per vehicle:
- command -> socket: from the on_command call to sendto() of the first SET_ATTITUDE_TARGET that
  carries that command (bridge clock; a repeat of an older command is not counted).
- command -> vehicle: from the same on_command call to the fake PX4 reading the packet (its
  record time; time.monotonic is one clock for all processes on Linux). Each command has its own
  thrust value, which identifies it at the vehicle.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from fpr_bringup.mavlink.config import BridgeConfig, VehicleConfig
from fpr_bringup.mavlink.core import BridgeCore
from fpr_bringup.mavlink.setpoints import SetpointRecord
from fpr_bringup.mavlink.thrust_model import ThrustModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fpr_bringup" / "test"))  # the fake PX4, not installed
from px4_responder import ResponderProcess  # noqa: E402

MAX_THRUST_N = 60.0
DRONES = (1, 2, 3)
DISTINCT_COMMANDS = 4000  # thrusts 20.00 .. 59.99 N in 0.01 N steps


def command_key(thrust_normalised: float) -> int:
    """The command number (mod DISTINCT_COMMANDS) a normalised thrust on the wire came from."""
    return round(thrust_normalised * MAX_THRUST_N * 100.0) - 2000


def feed_commands(core: BridgeCore, rate_hz: float, stop: threading.Event) -> None:
    """Commands for every drone at rate_hz; command k has thrust 20 + 0.01 (k mod DISTINCT_COMMANDS) N."""
    period, next_time, k = 1.0 / rate_hz, time.monotonic(), 0
    while not stop.is_set():
        thrust = 20.0 + 0.01 * (k % DISTINCT_COMMANDS)
        for drone in DRONES:
            core.on_command(drone, thrust, (0.05, -0.05, 0.3 * drone))
        k += 1
        next_time += period
        stop.wait(max(0.0, next_time - time.monotonic()))


def percentiles_ms(values: list[float]) -> str:
    if not values:
        return "p50      n/a   p99      n/a"
    p50, p99 = np.percentile(np.array(values) * 1000.0, [50, 99])
    return f"p50 {p50:6.3f} ms  p99 {p99:6.3f} ms  (n = {len(values)})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=100.0, help="setpoint rate per vehicle [Hz]")
    parser.add_argument("--command-rate", type=float, default=100.0, help="on_command rate per drone [Hz]")
    parser.add_argument("--duration", type=float, default=10.0, help="measured seconds")
    parser.add_argument("--idle", type=float, default=5.0, help="seconds of idle CPU measurement")
    parser.add_argument("--px4-streams", action="store_true", help="fake PX4s stream like PX4 (~430 msg/s)")
    parser.add_argument("--no-configure-streams", dest="configure_streams", action="store_false",
                        help="do not ask the vehicles for the used streams only")
    args = parser.parse_args()
    if (args.duration + 2.0) * args.command_rate >= DISTINCT_COMMANDS:
        parser.error(f"--duration x --command-rate must stay below {DISTINCT_COMMANDS} commands "
                     f"(each needs its own thrust)")

    thrust_model = ThrustModel.from_params({"model": "max_thrust", "max_thrust_N": MAX_THRUST_N})
    config = BridgeConfig(vehicles=tuple(VehicleConfig("udpin:127.0.0.1:0", drone, thrust_model) for drone in DRONES),
                          setpoint_rate_hz=args.rate, command_stale_ms=500.0,
                          configure_streams=args.configure_streams)
    sent: list[SetpointRecord] = []
    with tempfile.TemporaryDirectory(prefix="bench_mavlink_") as workdir, \
            BridgeCore(config, on_setpoint_sent=sent.append) as core:
        core.start()
        responders = []
        try:
            for drone in DRONES:
                port = int(core.link_status(drone).local_address.rsplit(":", 1)[1])
                responders.append(ResponderProcess(port, Path(workdir) / f"px4_{drone}.jsonl", system_id=drone,
                                                   duration_s=args.duration + args.idle + 30.0,
                                                   extra_args=("--px4-streams",) if args.px4_streams else ()
                                                   ).start())
            deadline = time.monotonic() + 10.0
            while not all(core.link_status(drone).connected for drone in DRONES):
                if time.monotonic() > deadline:
                    print("vehicles did not connect", file=sys.stderr)
                    return 1
                time.sleep(0.05)
            time.sleep(2.0)  # stream requests answered
            messages_before = sum(core.link_status(drone).link.messages_accepted for drone in DRONES)
            cpu_before, wall_before = time.process_time(), time.monotonic()
            time.sleep(args.idle)
            idle_cpu = (time.process_time() - cpu_before) / (time.monotonic() - wall_before)
            idle_rate = (sum(core.link_status(drone).link.messages_accepted for drone in DRONES)
                         - messages_before) / args.idle / len(DRONES)
            stop = threading.Event()
            feeder = threading.Thread(target=feed_commands, args=(core, args.command_rate, stop), daemon=True)
            feeder.start()
            time.sleep(1.0)  # settle
            start = time.monotonic()
            time.sleep(args.duration)
            end = time.monotonic()
            ages = {drone: core.command_timing(drone).age_ms for drone in DRONES}
            stop.set()
            feeder.join()
            time.sleep(0.2)  # let the last packets arrive
            core.close()  # before the commands go stale: no failsafe at the end of the run
            records = {drone: responder.records("setpoint")
                       for drone, responder in zip(DRONES, responders, strict=True)}
        finally:
            for responder in responders:
                responder.stop()

    print(f"MAVLink bridge, {len(DRONES)} vehicles, setpoints at {args.rate:g} Hz, "
          f"commands at {args.command_rate:g} Hz per drone, {args.duration:g} s measured")
    print(f"  idle: {100 * idle_cpu:5.1f} % of a core, {idle_rate:6.1f} messages/s received per vehicle "
          f"(px4 streams {'on' if args.px4_streams else 'off'}, configure_streams {args.configure_streams})")
    for drone in DRONES:
        window = [record for record in sent if record.drone_index == drone and start <= record.sent_at_s <= end]
        first_sends = [record for record in window if record.first_send_of_command]
        to_socket = [record.sent_at_s - record.command_received_at_s for record in first_sends]
        received_at = {command_key(record.thrust): record.command_received_at_s for record in first_sends}
        arrivals = [record for record in records[drone] if start <= record["t"] <= end]
        to_vehicle: dict[int, float] = {}  # first arrival of each command, as for the socket latency
        for record in arrivals:
            key = command_key(record["thrust"])
            if key in received_at and key not in to_vehicle:
                to_vehicle[key] = record["t"] - received_at[key]
        vehicle_rate = (len(arrivals) - 1) / (arrivals[-1]["t"] - arrivals[0]["t"]) if len(arrivals) > 1 else 0.0
        print(f"  drone {drone}: rate at vehicle {vehicle_rate:7.2f} Hz, sent {len(window) / (end - start):7.2f} Hz")
        print(f"           command -> socket   {percentiles_ms(to_socket)}")
        print(f"           command -> vehicle  {percentiles_ms(list(to_vehicle.values()))}")
        age = ages[drone]
        print("           command age at send " + ("n/a" if age is None else
                                                   "p50 {:6.3f} ms  p95 {:6.3f} ms  max {:6.3f} ms".format(*age)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
