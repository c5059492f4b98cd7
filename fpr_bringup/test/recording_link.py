"""A stand-in for MavlinkLink in the bridge's unit tests: encodes with pymavlink and records what it is given to send."""
from pymavlink.dialects.v20 import common as mavlink2


class RecordingLink:
    """Encodes with pymavlink like MavlinkLink and keeps every message it is given to send."""

    def __init__(self, peer_address=("127.0.0.1", 14580)):
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=191)
        self.peer_address = peer_address  # None: nothing heard from the vehicle yet
        self.sent = []

    def send(self, message):
        self.sent.append(message)
        return 0.0
