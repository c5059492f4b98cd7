"""MAVLink link of fpr_bringup.mavlink.link on 127.0.0.1: parsing, PX4 mode names, source filtering, signing;
and the fake PX4's offboard rule that the bridge's tests rely on."""
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2
from px4_responder import ResponderProcess

from fpr_bringup.mavlink.link import (
    MavlinkLink,
    load_signing_key,
    mav_result_name,
    parse_connection,
    px4_custom_mode,
    px4_flight_mode_name,
    px4_mode_parts,
)

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))
BRIDGE_SYSTEM, BRIDGE_COMPONENT = 245, 191


def wait_until(predicate, timeout_s, poll=None, interval_s=0.01):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if poll is not None:
            poll()
        if predicate():
            return True
        time.sleep(interval_s)
    return False


def listening_link(expected_system=1, signing_key=None):
    return MavlinkLink("udpin:127.0.0.1:0", expected_system=expected_system, expected_component=1,
                       source_system=BRIDGE_SYSTEM, source_component=BRIDGE_COMPONENT, signing_key=signing_key)


def vehicle_link(port, system_id=1, signing_key=None):
    """A link playing the vehicle: it sends to the listening link and accepts the bridge's ids."""
    return MavlinkLink(f"udpout:127.0.0.1:{port}", expected_system=BRIDGE_SYSTEM, expected_component=BRIDGE_COMPONENT,
                       source_system=system_id, source_component=1, signing_key=signing_key)


def heartbeat(link):
    return link.mav.heartbeat_encode(2, 12, 0, 0, 3)  # quadrotor, PX4, standby


@pytest.fixture
def links():
    opened = []

    def make(factory, *args, **kwargs):
        link = factory(*args, **kwargs)
        opened.append(link)
        return link

    yield make
    for link in opened:
        link.close()


# -- connection strings, keys, mode names --
def test_parse_connection():
    assert str(parse_connection("udpin:0.0.0.0:14540")) == "udpin:0.0.0.0:14540"
    endpoint = parse_connection("udpout:127.0.0.1:14580")
    assert (endpoint.mode, endpoint.host, endpoint.port) == ("udpout", "127.0.0.1", 14580)
    assert parse_connection("udpin:127.0.0.1:0").port == 0


@pytest.mark.parametrize("text", ["udp:127.0.0.1:14540", "udpin:14540", "udpin::14540", "udpin:host:port",
                                  "udpin:127.0.0.1:70000", "udpout:127.0.0.1:0", "tcp:127.0.0.1:5760"])
def test_bad_connection_strings_are_rejected_with_the_string(text):
    with pytest.raises(ValueError, match="connection"):
        parse_connection(text)


def test_signing_key_sources(tmp_path):
    assert load_signing_key() is None
    assert load_signing_key(KEY.hex()) == KEY
    hex_file = tmp_path / "key.hex"
    hex_file.write_text(KEY.hex().upper() + "\n")
    assert load_signing_key(key_file=hex_file) == KEY
    raw_file = tmp_path / "key.bin"
    raw_file.write_bytes(KEY)
    assert load_signing_key(key_file=raw_file) == KEY


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"key_hex": "00" * 16}, "32 bytes"),
    ({"key_hex": "zz" * 32}, "not a hex string"),
    ({"key_hex": "00" * 32, "key_file": "/nonexistent"}, "not both"),
])
def test_bad_signing_keys_are_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        load_signing_key(**kwargs)


@pytest.mark.parametrize(("main", "sub", "name"), [
    (6, 0, "OFFBOARD"), (4, 3, "AUTO_LOITER"), (4, 6, "AUTO_LAND"), (3, 0, "POSCTL"), (3, 1, "POSCTL_ORBIT"),
    (7, 0, "STABILIZED"), (10, 0, "TERMINATION"), (4, 11, "AUTO_EXTERNAL1"), (42, 1, "UNKNOWN_MAIN42_SUB1"),
])
def test_px4_custom_mode_names(main, sub, name):
    word = px4_custom_mode(main, sub)
    assert word == (main << 16) | (sub << 24)
    assert px4_mode_parts(word) == (main, sub)
    assert px4_flight_mode_name(word) == name


def test_mav_result_names():
    assert mav_result_name(0) == "MAV_RESULT_ACCEPTED"
    assert mav_result_name(2) == "MAV_RESULT_DENIED"
    assert mav_result_name(200) == "MAV_RESULT_200"


# -- link behaviour on loopback --
def test_listening_link_learns_its_peer_and_answers(links):
    bridge = links(listening_link)
    vehicle = links(vehicle_link, bridge.local_address[1])
    assert bridge.poll() == []  # nothing yet, and no blocking
    assert bridge.send(heartbeat(bridge)) is None  # no peer known yet
    assert vehicle.send(heartbeat(vehicle)) is not None
    received = []
    assert wait_until(lambda: received, 2.0, poll=lambda: received.extend(bridge.poll()))
    assert received[0].get_type() == "HEARTBEAT"
    assert bridge.peer_address[1] == vehicle.local_address[1]
    assert bridge.send(heartbeat(bridge)) is not None
    answered = []
    assert wait_until(lambda: answered, 2.0, poll=lambda: answered.extend(vehicle.poll()))
    counters = bridge.counters()
    assert (counters.messages_accepted, counters.send_skipped_no_peer, counters.messages_sent) == (1, 1, 1)


def test_other_system_ids_are_dropped_and_cannot_become_the_peer(links):
    bridge = links(listening_link, expected_system=1)
    intruder = links(vehicle_link, bridge.local_address[1], system_id=7)
    for _ in range(5):
        intruder.send(heartbeat(intruder))
    assert wait_until(lambda: bridge.counters().rejected_wrong_source >= 5, 2.0, poll=bridge.poll)
    assert bridge.peer_address is None
    assert bridge.counters().messages_accepted == 0


def test_garbage_datagrams_are_counted_not_raised(links):
    bridge = links(listening_link)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        raw.sendto(b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00garbage-with-bad-crc", bridge.local_address)
        raw.sendto(b"no mavlink at all", bridge.local_address)
    assert wait_until(lambda: bridge.counters().datagrams_received == 2, 2.0, poll=bridge.poll)
    assert bridge.counters().messages_accepted == 0
    assert bridge.peer_address is None


def heartbeat_frame(system_id=1):
    """One packed HEARTBEAT frame from `system_id`, as bytes (pymavlink's own packing, not the link's)."""
    sender = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=1)
    return bytes(sender.heartbeat_encode(2, 12, 0, 0, 3).pack(sender))


FRAME = heartbeat_frame()


# (name, datagrams sent in this order, valid frames among them, datagrams and bytes the parser drops as garbage)
DATAGRAM_CASES = [
    *[(f"{n}-byte frame start, then a frame", [FRAME[:n], FRAME], 1, 1, n) for n in range(1, len(FRAME))],
    *[(f"{n} magic bytes, then a frame", [b"\xfd" * n, FRAME], 1, 1, n) for n in (1, 2, 3, 5, 13)],
    ("truncated frame, then a frame", [FRAME[:-1], FRAME], 1, 1, len(FRAME) - 1),
    ("garbage prefix and a frame in one datagram", [b"\x01\x02\x03" + FRAME], 1, 0, 0),
    # a stray magic byte's false header claims more bytes than follow, or fails its checks: rescanned past it
    ("a stray v2 magic byte and a frame in one datagram", [b"\xfd" + FRAME], 1, 1, 1),
    ("a stray v1 magic byte and a frame in one datagram", [b"\xfe" + FRAME], 1, 1, 1),
    ("a stray magic byte and fifteen frames in one datagram", [b"\xfd" + FRAME * 15], 15, 1, 1),
    ("stray magic bytes between frames", [b"\xfd\xfd" + FRAME + b"\xfe" + FRAME], 2, 1, 3),
    ("a frame with a stray header after it, then a frame", [FRAME + FRAME[:4], FRAME], 2, 1, 4),
    ("two frames in one datagram", [FRAME + FRAME], 2, 0, 0),
    ("five short datagrams, then five frames", [FRAME[:2]] * 5 + [FRAME] * 5, 5, 5, 10),
]


@pytest.mark.faults
@pytest.mark.parametrize(("datagrams", "frames", "garbage_datagrams", "garbage_bytes"),
                         [case[1:] for case in DATAGRAM_CASES], ids=[case[0] for case in DATAGRAM_CASES])
def test_each_datagram_is_parsed_on_its_own(links, datagrams, frames, garbage_datagrams, garbage_bytes):
    bridge = links(listening_link)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        for datagram in datagrams:
            raw.sendto(datagram, bridge.local_address)
    received = []
    assert wait_until(lambda: bridge.counters().datagrams_received == len(datagrams), 2.0,
                      poll=lambda: received.extend(bridge.poll()))
    assert [message.get_type() for message in received] == ["HEARTBEAT"] * frames
    counters = bridge.counters()
    assert (counters.garbage_datagrams, counters.garbage_bytes) == (garbage_datagrams, garbage_bytes)
    assert bridge.peer_address is not None


@pytest.mark.parametrize(("vehicle_key", "accepted"), [(KEY, True), (None, False), (OTHER_KEY, False)])
def test_signing_accepts_only_the_configured_key(links, vehicle_key, accepted):
    bridge = links(listening_link, signing_key=KEY)
    vehicle = links(vehicle_link, bridge.local_address[1], signing_key=vehicle_key)
    for _ in range(3):
        vehicle.send(heartbeat(vehicle))
    assert wait_until(lambda: bridge.counters().datagrams_received == 3, 2.0, poll=bridge.poll)
    counters = bridge.counters()
    assert counters.messages_accepted == (3 if accepted else 0)
    assert counters.rejected_signature == (0 if accepted else 3)
    assert (bridge.peer_address is not None) == accepted


def test_signed_link_signs_what_it_sends(links):
    bridge = links(listening_link, signing_key=KEY)
    vehicle = links(vehicle_link, bridge.local_address[1], signing_key=KEY)
    vehicle.send(heartbeat(vehicle))
    assert wait_until(lambda: bridge.peer_address is not None, 2.0, poll=bridge.poll)
    bridge.send(heartbeat(bridge))
    received = []
    assert wait_until(lambda: received, 2.0, poll=lambda: received.extend(vehicle.poll()))
    assert received[0].get_signed()


# -- the fake PX4 used by the bridge's tests --
def test_fake_px4_grants_offboard_only_after_a_second_of_setpoints(links, tmp_path):
    bridge = links(listening_link)
    with ResponderProcess(bridge.local_address[1], tmp_path / "px4.jsonl", extra_args=("--heartbeat-rate", "5")) as px4:
        assert wait_until(lambda: bridge.peer_address is not None, 5.0, poll=bridge.poll)

        def set_offboard():
            bridge.send(bridge.mav.command_long_encode(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
            acks = []
            assert wait_until(lambda: acks, 2.0, poll=lambda: acks.extend(
                m for m in bridge.poll() if m.get_type() == "COMMAND_ACK"))
            return acks[0].result

        assert set_offboard() == 1  # MAV_RESULT_TEMPORARILY_REJECTED: no setpoints yet
        start = time.monotonic()
        while time.monotonic() - start < 1.3:
            bridge.send(bridge.mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5))
            bridge.poll()
            time.sleep(0.02)
        assert set_offboard() == 0  # MAV_RESULT_ACCEPTED
        assert px4.records("mode")[-1]["main"] == 6
