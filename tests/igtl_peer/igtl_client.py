"""An OpenIGTLink client written from the protocol description (openigtlink.org, "OpenIGTLink Protocol
Description", version 1 and 2 headers), independent of ioct-hostd's C++ code: the 58-byte header, CRC-64
ECMA-182, and the IMAGE, TRANSFORM, POINT, STRING, STATUS and POLYDATA bodies. numpy for the volume and for a CRC over
100 MB that takes seconds, not minutes."""
import socket
import struct
import time

import numpy as np

HEADER = struct.Struct(">H12s20sQQQ")  # version, type, device name, timestamp, body size, CRC
assert HEADER.size == 58
POLY = 0x42F0E1EBA9EA3693
MASK = (1 << 64) - 1


def _byte_table():
    table = []
    for b in range(256):
        crc = b << 56
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & MASK if crc & (1 << 63) else (crc << 1) & MASK
        table.append(crc)
    return table


TABLE = _byte_table()
TABLE_NP = np.array(TABLE, dtype=np.uint64)
CHUNK = 4096


def _crc_bytes(data, crc=0):
    for b in data:
        crc = TABLE[((crc >> 56) ^ b) & 0xFF] ^ ((crc << 8) & MASK)
    return crc


def _shift_tables():
    # S[k][b]: the register b << 8k after CHUNK zero bytes (the CRC is linear in the register).
    registers = np.array([b << (8 * k) for k in range(8) for b in range(256)], dtype=np.uint64)
    for _ in range(CHUNK):
        registers = TABLE_NP[(registers >> np.uint64(56)) & np.uint64(0xFF)] ^ (registers << np.uint64(8))
    return [registers[256 * k:256 * (k + 1)].tolist() for k in range(8)]


_SHIFT = None


def crc64(data):
    """CRC-64 ECMA-182 as OpenIGTLink: MSB first, initial 0, no final xor."""
    global _SHIFT
    if len(data) < 1 << 16:
        return _crc_bytes(data)
    if _SHIFT is None:
        _SHIFT = _shift_tables()
    rows = len(data) // CHUNK
    chunks = np.frombuffer(data, dtype=np.uint8, count=rows * CHUNK).reshape(rows, CHUNK).T.copy()
    crc = np.zeros(rows, dtype=np.uint64)
    for column in chunks:  # every chunk's CRC at once, one byte position at a time
        crc = TABLE_NP[((crc >> np.uint64(56)) ^ column) & np.uint64(0xFF)] ^ (crc << np.uint64(8))
    total = 0
    for chunk_crc in crc.tolist():
        shifted = 0
        for k in range(8):
            shifted ^= _SHIFT[k][(total >> (8 * k)) & 0xFF]
        total = shifted ^ chunk_crc
    return _crc_bytes(memoryview(data)[rows * CHUNK:], total)


def timestamp_now():
    now = time.time()
    seconds = int(now)
    return (seconds << 32) | int((now - seconds) * (1 << 32))


def pack(type_name, device, body, version=1, crc=None, timestamp=None):
    header = HEADER.pack(version, type_name.encode(), device.encode(), timestamp_now() if timestamp is None else timestamp,
                         len(body), crc64(body) if crc is None else crc)
    return header + body


def pack_v2(type_name, device, content, metadata=b"", message_id=1):
    """A version 2 message: extended header (12 bytes), content, metadata header and metadata."""
    metadata_header = struct.pack(">H", 1) + struct.pack(">HHI", 3, 3, len(metadata))  # one entry, key "xyz"
    meta = b"xyz" + metadata
    body = struct.pack(">HHII", 12, len(metadata_header), len(meta), message_id) + content + metadata_header + meta
    return pack(type_name, device, body, version=2)


def point_body(points):
    """points: (name, group, (r, g, b, a), (x, y, z) mm RAS, radius mm, owner)."""
    out = b""
    for name, group, rgba, position, radius, owner in points:
        out += struct.pack(">64s32s4B3ff20s", name.encode(), group.encode(), *rgba, *position, radius, owner.encode())
    return out


def string_body(text):
    data = text.encode("ascii")
    return struct.pack(">HH", 3, len(data)) + data


class Message:
    def __init__(self, version, type_name, device, timestamp, body, crc):
        self.version, self.type, self.device, self.timestamp, self.body, self.crc = \
            version, type_name, device, timestamp, body, crc

    def crc_ok(self):
        return crc64(self.body) == self.crc

    def image(self):
        """(header dict, voxels as an array shaped [k][j][i] of the IMAGE's axes)."""
        (version, components, scalar, endian, coordinate, *rest) = struct.unpack_from(">HBBBB3H12f3H3H", self.body)
        size = rest[0:3]
        matrix = np.array(rest[3:15], dtype=np.float64)
        axes = matrix[0:9].reshape(3, 3).T  # columns: i, j, k axes scaled by spacing
        center = matrix[9:12]
        dtype = {3: np.uint8, 5: np.dtype("<u2") if endian == 2 else np.dtype(">u2")}[scalar]
        voxels = np.frombuffer(self.body, dtype=dtype, offset=72).reshape(size[2], size[1], size[0])
        return {"version": version, "components": components, "scalar": scalar, "coordinate": coordinate,
                "size": size, "axes": axes, "center": center, "subvolume": rest[15:21]}, voxels

    def transform(self):
        values = struct.unpack(">12f", self.body)
        matrix = np.eye(4)
        matrix[0:3, 0:3] = np.array(values[0:9]).reshape(3, 3).T  # R11 R21 R31 first
        matrix[0:3, 3] = values[9:12]
        return matrix

    def points(self):
        out = []
        for at in range(0, len(self.body), 136):
            name, group, r, g, b, a, x, y, z, radius, owner = struct.unpack_from(">64s32s4B3ff20s", self.body, at)
            out.append({"name": name.rstrip(b"\0").decode(), "position": (x, y, z), "owner": owner.rstrip(b"\0").decode()})
        return out

    def string(self):
        encoding, length = struct.unpack_from(">HH", self.body)
        return self.body[4:4 + length].decode()

    def polydata(self):
        """(points as an n x 3 array, RAS mm; the line cells as lists of point indices). Only points and lines:
        vertices, polygons, triangle strips and attributes must be absent (what ioct sends)."""
        counts = struct.unpack_from(">10I", self.body)
        npoints, nvertices, size_vertices, nlines, size_lines = counts[0:5]
        if nvertices or size_vertices or any(counts[5:10]):
            raise ValueError(f"POLYDATA with more than points and lines: {counts}")
        points = np.array(struct.unpack_from(f">{3 * npoints}f", self.body, 40), dtype=np.float64).reshape(npoints, 3)
        at = 40 + 12 * npoints
        cells = struct.unpack_from(f">{size_lines // 4}I", self.body, at)
        if 40 + 12 * npoints + size_lines != len(self.body):
            raise ValueError(f"POLYDATA body of {len(self.body)} bytes; its counts need {at + size_lines}")
        lines, n = [], 0
        while n < len(cells):
            lines.append(list(cells[n + 1:n + 1 + cells[n]]))
            n += 1 + cells[n]
        if len(lines) != nlines:
            raise ValueError(f"POLYDATA NLINES {nlines} but {len(lines)} line cells")
        return points, lines

    def status(self):
        code, subcode, name = struct.unpack_from(">HQ20s", self.body)
        return {"code": code, "subcode": subcode, "name": name.rstrip(b"\0").decode(),
                "message": self.body[30:].rstrip(b"\0").decode()}


class Client:
    def __init__(self, port, timeout_s=10):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        self.buffer = bytearray()
        self.kept = []

    def close(self):
        self.sock.close()

    def send(self, data):
        self.sock.sendall(data)

    def _fill(self, deadline):
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return False
        self.sock.settimeout(remaining)
        try:
            chunk = self.sock.recv(1 << 22)
        except socket.timeout:
            return False
        if not chunk:
            raise ConnectionError("ioct-hostd closed the OpenIGTLink connection")
        self.buffer += chunk
        return True

    def receive(self, timeout_s=10):
        deadline = time.monotonic() + timeout_s
        while True:
            if len(self.buffer) >= HEADER.size:
                version, type_name, device, timestamp, size, crc = HEADER.unpack_from(self.buffer)
                if len(self.buffer) >= HEADER.size + size:
                    body = bytes(self.buffer[HEADER.size:HEADER.size + size])
                    del self.buffer[:HEADER.size + size]
                    return Message(version, type_name.rstrip(b"\0").decode(), device.rstrip(b"\0").decode(),
                                   timestamp, body, crc)
            if not self._fill(deadline):
                return None

    def receive_from(self, type_name, device, timeout_s=10):
        """The next (type, device) message; the others that come first are kept for later calls."""
        for n, message in enumerate(self.kept):
            if message.type == type_name and message.device == device:
                return self.kept.pop(n)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            message = self.receive(deadline - time.monotonic())
            if message is None:
                return None
            if message.type == type_name and message.device == device:
                return message
            self.kept.append(message)
        return None

    def closed_within(self, timeout_s):
        deadline = time.monotonic() + timeout_s
        try:
            while self._fill(deadline):
                self.buffer.clear()
        except (ConnectionError, ConnectionResetError):
            return True
        return False
