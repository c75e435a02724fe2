"""An independent CANopen master (raw python-can frames, no project code) against ioct-drive-sim.

Usage: profile_position_master_test.py PATH/TO/ioct-drive-sim
Starts the simulator on a private udp_multicast port with nodes 1,2,3 and checks, with plain CiA 301 /
CiA 402 frames: boot-up, SDO reads (device type, identity, segmented device name), SDO aborts for a
missing object, a read-only object and a wrong length, heartbeat production after writing 0x1017,
NMT start/stop/reset, enabling node 2 with controlword 6, 7, 15 and a profile-position move with the
new-set-point handshake (0x1F) until target reached. Exits 0 on success, 1 with a message otherwise.
"""
import os
import random
import subprocess
import sys
import time

import can

GROUP = "239.74.163.2"


class Failure(Exception):
    pass


def check(condition, message):
    if not condition:
        raise Failure(message)


class Master:
    def __init__(self, port):
        self.bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)

    def send(self, cob_id, data):
        self.bus.send(can.Message(arbitration_id=cob_id, data=bytes(data), is_extended_id=False))

    def wait_for(self, predicate, timeout=1.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            message = self.bus.recv(0.05)
            if message is not None and not message.is_error_frame and predicate(message):
                return message
        return None

    def sdo(self, node, request, timeout=0.5):
        self.send(0x600 + node, request)
        answer = self.wait_for(lambda m: m.arbitration_id == 0x580 + node, timeout)
        return None if answer is None else bytes(answer.data)

    def read(self, node, index, sub):
        """Expedited or segmented upload; returns bytes, or raises with the abort code."""
        answer = self.sdo(node, [0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0])
        check(answer is not None, f"node {node}: no SDO response for 0x{index:04X}:{sub:02X}")
        if answer[0] == 0x80:
            raise Failure(f"abort 0x{int.from_bytes(answer[4:8], 'little'):08X}")
        check(answer[0] & 0xE0 == 0x40, f"bad upload response {answer.hex()}")
        if answer[0] & 0x02:  # expedited
            size = 4 - ((answer[0] >> 2) & 3) if answer[0] & 0x01 else 4
            return answer[4:4 + size]
        size = int.from_bytes(answer[4:8], "little")
        data, toggle = b"", 0
        while True:
            segment = self.sdo(node, [0x60 | toggle << 4, 0, 0, 0, 0, 0, 0, 0])
            check(segment is not None and segment[0] & 0xE0 == 0x00, "bad upload segment")
            check((segment[0] >> 4) & 1 == toggle, "toggle bit not alternated")
            data += segment[1:8 - ((segment[0] >> 1) & 7)]
            if segment[0] & 1:
                break
            toggle ^= 1
        check(len(data) == size, f"segmented upload: {len(data)} bytes, {size} announced")
        return data

    def write(self, node, index, sub, value, size):
        """Expedited download with size indicated; returns the abort code or 0."""
        command = 0x23 | (4 - size) << 2
        answer = self.sdo(node, [command, index & 0xFF, index >> 8, sub] + list(value.to_bytes(4, "little", signed=value < 0)))
        check(answer is not None, f"node {node}: no SDO response writing 0x{index:04X}:{sub:02X}")
        if answer[0] == 0x80:
            return int.from_bytes(answer[4:8], "little")
        check(answer[0] == 0x60, f"bad download response {answer.hex()}")
        return 0

    def abort_code_of_read(self, node, index, sub):
        try:
            self.read(node, index, sub)
        except Failure as error:
            return str(error)
        return "no abort"


def u16(data):
    return int.from_bytes(data[:2], "little")


def i32(data):
    return int.from_bytes(data[:4], "little", signed=True)


def run(simulator):
    port = random.randint(30000, 50000)
    master = Master(port)
    process = subprocess.Popen([simulator, "--can", f"udp_multicast:{GROUP}:{port}", "--nodes", "1,2,3", "--seed", "7",
                                "--no-stdin"], stdout=subprocess.PIPE, text=True)
    try:
        check("serving" in process.stdout.readline(), "simulator did not start")
        booted = set()
        end = time.monotonic() + 2
        while len(booted) < 3 and time.monotonic() < end:
            m = master.wait_for(lambda m: 0x701 <= m.arbitration_id <= 0x703 and bytes(m.data) == b"\x00", 0.2)
            if m is not None:
                booted.add(m.arbitration_id - 0x700)
        if len(booted) < 3:  # we may have joined after the boot-up: reset them to see it
            master.send(0x000, [0x81, 0])
            for node in (1, 2, 3):
                check(master.wait_for(lambda m, n=node: m.arbitration_id == 0x700 + n and bytes(m.data) == b"\x00", 2),
                      f"node {node}: no boot-up after NMT reset")
        node = 2
        check(int.from_bytes(master.read(node, 0x1000, 0), "little") == 0x00020192, "device type is not a CiA 402 servo")
        check(master.read(node, 0x1018, 0)[0] >= 4, "identity object has fewer than 4 entries")
        check(master.read(node, 0x1008, 0).startswith(b"ioct-drive-sim"), "segmented device name")
        check("0x06020000" in master.abort_code_of_read(node, 0x2000, 0), "missing object must abort 0x06020000")
        check(master.write(node, 0x6041, 0, 1, 2) == 0x06010002, "statusword must be read-only (0x06010002)")
        check(master.write(node, 0x6040, 0, 6, 4) == 0x06070012, "4 bytes to a u16 must abort 0x06070012")
        # Heartbeat producer: 50 ms, then count for 0.5 s.
        check(master.write(node, 0x1017, 0, 50, 2) == 0, "write 0x1017")
        beats, end = 0, time.monotonic() + 0.5
        while time.monotonic() < end:
            if master.wait_for(lambda m: m.arbitration_id == 0x702, 0.1) is not None:
                beats += 1
        check(6 <= beats <= 14, f"{beats} heartbeats in 0.5 s at 50 ms")
        # NMT start node 2 -> operational heartbeats.
        master.send(0x000, [0x01, node])
        check(master.wait_for(lambda m: m.arbitration_id == 0x702 and m.data[0] == 0x05, 1), "no operational heartbeat")
        # CiA 402: profile position mode, enable with 6, 7, 15.
        check(master.write(node, 0x6060, 0, 1, 1) == 0, "write 0x6060 = 1")
        check(master.read(node, 0x6061, 0)[0] == 1, "0x6061 does not show profile position")
        expected = {6: 0x21, 7: 0x23, 15: 0x27}
        for controlword, state in expected.items():
            check(master.write(node, 0x6040, 0, controlword, 2) == 0, f"controlword {controlword}")
            statusword = u16(master.read(node, 0x6041, 0))
            check(statusword & 0x6F == state, f"after controlword {controlword}: statusword 0x{statusword:04X}")
        start = i32(master.read(node, 0x6064, 0))
        target = start + 25000  # 2.5 mm at 10 counts/um
        check(master.write(node, 0x6081, 0, 100000, 4) == 0, "profile velocity")
        check(master.write(node, 0x6083, 0, 1000000, 4) == 0, "profile acceleration")
        check(master.write(node, 0x6084, 0, 1000000, 4) == 0, "profile deceleration")
        check(master.write(node, 0x607A, 0, target, 4) == 0, "target position")
        check(master.write(node, 0x6040, 0, 0x1F, 2) == 0, "new set-point")
        acknowledged, reached, t0 = False, False, time.monotonic()
        while time.monotonic() - t0 < 5:
            statusword = u16(master.read(node, 0x6041, 0))
            if statusword & 0x1000 and not acknowledged:
                acknowledged = True
                check(master.write(node, 0x6040, 0, 0x0F, 2) == 0, "clear new set-point")
            if acknowledged and statusword & 0x0400 and not statusword & 0x1000:
                reached = True
                break
            time.sleep(0.01)
        check(acknowledged, "set-point never acknowledged (statusword bit 12)")
        check(reached, "target never reached (statusword bit 10)")
        position = i32(master.read(node, 0x6064, 0))
        check(abs(position - target) <= 20, f"position {position}, target {target}")
        print(f"node {node}: moved {start} -> {position} counts in {time.monotonic() - t0:.2f} s")
        # NMT stop: no SDO; heartbeat shows stopped. Reset: boot-up, object dictionary defaults.
        master.send(0x000, [0x02, node])
        check(master.wait_for(lambda m: m.arbitration_id == 0x702 and m.data[0] == 0x04, 1), "no stopped heartbeat")
        check(master.sdo(node, [0x40, 0x00, 0x10, 0, 0, 0, 0, 0], 0.3) is None, "SDO answered while stopped")
        master.send(0x000, [0x81, node])
        check(master.wait_for(lambda m: m.arbitration_id == 0x702 and bytes(m.data) == b"\x00", 1), "no boot-up after reset")
        check(u16(master.read(node, 0x1017, 0)) == 100, "0x1017 not back to its default after reset node")
        check(abs(i32(master.read(node, 0x6064, 0)) - target) <= 20, "the stage must stay where it is across a reset")
        print("independent CANopen master: all checks passed")
        return 0
    except Failure as error:
        print(f"FAILED: {error}", file=sys.stderr)
        return 1
    finally:
        process.terminate()
        process.wait(5)
        master.bus.shutdown()


if __name__ == "__main__":
    sys.exit(run(os.path.abspath(sys.argv[1])))
