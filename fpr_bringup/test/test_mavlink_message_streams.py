"""SET_MESSAGE_INTERVAL requests of fpr_bringup.mavlink.message_streams on a recording link: one at a time, retries."""
from pymavlink.dialects.v20 import common as mavlink2

from fpr_bringup.mavlink.message_streams import STREAM_RETRY_S, StreamRequests
from mavlink_fakes import RecordingLink

ACK_TIMEOUT_S = 0.5
ATTEMPTS = 2
TELEMETRY_RATE_HZ = 40.0
ATTITUDE_QUATERNION, LOCAL_POSITION_NED, SYS_STATUS, VFR_HUD = 31, 32, 1, 74  # message ids, common.xml
ACCEPTED, FAILED = 0, 4  # MAV_RESULT


def make(peer_address=("127.0.0.1", 14580)):
    link = RecordingLink(peer_address)
    return link, StreamRequests(2, link, 3, 1, ack_timeout_s=ACK_TIMEOUT_S, attempts=ATTEMPTS,
                                telemetry_rate_hz=TELEMETRY_RATE_HZ)


def asked(link):
    """(message id, interval us) of every SET_MESSAGE_INTERVAL sent, in order."""
    assert all(message.command == 511 and message.target_system == 3 for message in link.sent)
    return [(int(message.param1), message.param2) for message in link.sent]


def test_the_used_streams_are_asked_for_one_request_at_a_time():
    link, streams = make()
    streams.ask_for_wanted()
    streams.poll(0.0)
    streams.poll(0.1)  # the first is still in flight
    assert asked(link) == [(ATTITUDE_QUATERNION, 1e6 / TELEMETRY_RATE_HZ)]
    for now in (0.2, 0.3):
        streams.on_ack(ACCEPTED, now)
        streams.poll(now)
    assert asked(link) == [(ATTITUDE_QUATERNION, 1e6 / TELEMETRY_RATE_HZ),
                           (LOCAL_POSITION_NED, 1e6 / TELEMETRY_RATE_HZ), (SYS_STATUS, 1e6)]
    streams.on_ack(ACCEPTED, 0.4)
    assert streams.configured == 3


def test_nothing_goes_out_before_the_vehicle_was_heard():
    link, streams = make(peer_address=None)
    streams.ask_for_wanted()
    streams.poll(0.0)
    assert link.sent == []


def test_an_unanswered_request_is_asked_again_after_a_quiet_time_then_given_up():
    link, streams = make()
    streams.stop(VFR_HUD, 0.0)
    streams.poll(0.0)
    streams.poll(ACK_TIMEOUT_S)  # timed out: quiet for another ack_timeout_s, then asked again
    assert len(link.sent) == 1
    streams.poll(2 * ACK_TIMEOUT_S)
    assert asked(link) == [(VFR_HUD, -1.0)] * 2
    streams.poll(3 * ACK_TIMEOUT_S)
    streams.poll(10.0)
    assert len(link.sent) == ATTEMPTS


def test_a_late_ack_is_credited_to_no_request():
    link, streams = make()
    streams.stop(VFR_HUD, 0.0)
    streams.poll(0.0)
    streams.on_ack(ACCEPTED, ACK_TIMEOUT_S + 0.01)  # after the deadline
    assert streams.configured == 0


def test_a_refused_stop_is_not_asked_again_and_a_stop_is_repeated_only_after_the_retry_time():
    link, streams = make()
    streams.stop(VFR_HUD, 0.0)
    streams.poll(0.0)
    streams.on_ack(FAILED, 0.1)
    assert streams.refused_count == 1
    streams.stop(VFR_HUD, STREAM_RETRY_S + 1.0)
    streams.poll(STREAM_RETRY_S + 1.0)
    assert len(link.sent) == 1
    other = mavlink2.MAVLINK_MSG_ID_ATTITUDE
    streams.stop(other, 0.2)
    streams.poll(0.2)
    streams.on_ack(ACCEPTED, 0.3)
    streams.stop(other, 0.2 + STREAM_RETRY_S - 0.01)  # its stop was asked at 0.2
    streams.poll(0.2 + STREAM_RETRY_S - 0.01)
    assert asked(link)[1:] == [(other, -1.0)]
    streams.stop(other, 0.2 + STREAM_RETRY_S)
    streams.poll(0.2 + STREAM_RETRY_S)
    assert asked(link)[1:] == [(other, -1.0)] * 2
