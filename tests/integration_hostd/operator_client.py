"""The operator API's client side for the integration tests, written from proto/ioct/v1/operator.proto:
the Python code protoc generates at test time, and varint32 length-delimited frames over a socket
(docs/protocol.md)."""
import os
import socket
import subprocess
import sys
import time

PROTOCOL_VERSION = 1      # kProtocolVersion, proto/include/ioct/proto/protocol_version.h


def generate_python(protoc, proto_dir, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    files = [os.path.join(proto_dir, "ioct", "v1", name) for name in ("common.proto", "motion.proto", "operator.proto")]
    subprocess.run([protoc, f"--proto_path={proto_dir}", f"--python_out={out_dir}"] + files, check=True)
    sys.path.insert(0, out_dir)


class Link:
    """varint32 length-delimited frames over a socket (docs/protocol.md)."""

    def __init__(self, sock):
        self.sock = sock
        self.buffer = b""

    def send(self, message):
        payload = message.SerializeToString()
        size, prefix = len(payload), bytearray()
        while True:
            byte = size & 0x7F
            size >>= 7
            prefix.append(byte | (0x80 if size else 0))
            if not size:
                break
        self.sock.sendall(bytes(prefix) + payload)

    def receive(self, message_type, timeout_s):
        deadline = time.monotonic() + timeout_s
        while True:
            size, shift, used = 0, 0, 0
            for used, byte in enumerate(self.buffer[:5], start=1):
                size |= (byte & 0x7F) << shift
                shift += 7
                if not byte & 0x80:
                    break
            else:
                used = 0
            if used and len(self.buffer) >= used + size:
                payload, self.buffer = self.buffer[used:used + size], self.buffer[used + size:]
                message = message_type()
                message.ParseFromString(payload)
                return message
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            self.sock.settimeout(remaining)
            try:
                chunk = self.sock.recv(1 << 20)
            except socket.timeout:
                return None
            if not chunk:
                raise ConnectionError("ioct-hostd closed the operator connection")
            self.buffer += chunk


