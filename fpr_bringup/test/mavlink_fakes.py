"""Test doubles and shared values for the bridge's tests: a recording link, a fake clock, the thrust model."""
from pymavlink.dialects.v20 import common as mavlink2

from fpr_bringup.mavlink.thrust_model import ThrustModel
from independent_frames import FRD_FROM_FLU, NED_FROM_ENU, bryant

MAX_THRUST_N = 60.0
THRUST_MODEL = ThrustModel.from_params({"model": "max_thrust", "max_thrust_N": MAX_THRUST_N})


class RecordingLink:
    """Encodes with pymavlink like MavlinkLink and keeps every message it is given to send."""

    def __init__(self, peer_address=("127.0.0.1", 14580)):
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=191)
        self.peer_address = peer_address  # None: nothing heard from the vehicle yet
        self.sent = []

    def send(self, message):
        self.sent.append(message)
        return 0.0


class FakeClock:
    """A clock that stands still until the test moves `now`."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def expected_ned_frd_rotation(eta):
    """LOCAL_NED -> BODY_FRD rotation of the absolute Bryant angles eta (ENU/FLU), from the axis definitions."""
    return NED_FROM_ENU @ bryant(eta) @ FRD_FROM_FLU
