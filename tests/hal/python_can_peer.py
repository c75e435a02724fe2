"""A python-can peer on the udp_multicast bus for python_can_interop_test.cc.

Usage: python_can_peer.py GROUP PORT
Prints "ready", then answers every frame with id 0x100..0x17F by the same data reversed on id + 0x400
(extended frames keep their kind), and exits on a frame with id 0x7E0. Python-can receives its own
frames on this interface, so answers (0x500..0x57F) are ignored.
"""
import sys

import can


def main() -> int:
    group, port = sys.argv[1], int(sys.argv[2])
    bus = can.Bus(interface="udp_multicast", channel=group, port=port)
    print("ready", flush=True)
    try:
        while True:
            message = bus.recv(10.0)
            if message is None:
                print("peer: no frame for 10 s", file=sys.stderr)
                return 1
            if message.arbitration_id == 0x7E0 and not message.is_extended_id:
                return 0
            if 0x100 <= message.arbitration_id < 0x180:
                answer = can.Message(arbitration_id=message.arbitration_id + 0x400,
                                     is_extended_id=message.is_extended_id,
                                     data=bytes(reversed(message.data)))
                bus.send(answer)
                print("answered 0x%X dlc %d" % (message.arbitration_id, message.dlc), flush=True)
    finally:
        bus.shutdown()


if __name__ == "__main__":
    sys.exit(main())
