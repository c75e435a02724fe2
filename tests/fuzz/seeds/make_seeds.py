#!/usr/bin/env python3
"""Writes the fuzz targets' seed corpora (tests/fuzz/seeds/<target>/): a few tiny valid inputs per
target, about 4 KB in all. Rerun after a format change: python3 make_seeds.py (standard library only).

Each seed is the smallest file of its kind that the reader accepts, so the fuzzer starts from inputs
that reach past the magic and header checks."""
import gzip
import io
import os
import struct
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))


def write(target, name, data):
    folder = os.path.join(HERE, target)
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, name), "wb") as out:
        out.write(data)


def nrrd_header(type_name, encoding, extra=""):
    # The layout of host/src/nrrd_io.cc's WriteNrrd: sizes Z X Y = 4 3 2.
    return ("NRRD0004\ntype: %s\ndimension: 3\nspace: left-posterior-superior\nsizes: 4 3 2\n"
            "space directions: (0,0,-0.0033) (0.0025,0,0) (0,-0.025,0)\nkinds: domain domain domain\n"
            "endian: little\nencoding: %s\n%sioct_lost_bscans:=1\n\n" % (type_name, encoding, extra)).encode()


samples = bytes(range(24))
write("nrrd", "raw_uint8.nrrd", nrrd_header("uint8", "raw") + samples)
write("nrrd", "gzip_uint16.nrrd",
      nrrd_header("uint16", "gzip", "byte skip: 2\n") + gzip.compress(b"\0\0" + samples * 2, mtime=0))

def npy(descr, fortran, shape, data):
    # numpy.lib.format version 1.0: magic, header length, dict literal padded to 64 bytes with '\n'.
    text = "{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" % (descr, fortran, shape)
    text += " " * (63 - (10 + len(text)) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text.encode() + data


members = {"data.npy": npy("|u1", False, "(4, 3, 2)", bytes(range(24))),
           "pos.npy": npy("<f8", False, "(6,)", struct.pack("<6d", 0.5, -0.25, 1.0, 2.0, 3.0, 4.0))}
for name, method in (("stored.npz", zipfile.ZIP_STORED), ("deflate.npz", zipfile.ZIP_DEFLATED)):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", method) as archive:
        for member, content in members.items():
            archive.writestr(zipfile.ZipInfo(member, date_time=(1980, 1, 1, 0, 0, 0)), content, method)
    write("npz", name, buffer.getvalue())
write("npz", "fortran_uint16.npy", npy("<u2", True, "(4, 3, 2)", bytes(range(48))))

# Heidelberg .vol: 2048-byte header, 2 x 2 SLO, one B-scan of SizeX 4 x SizeZ 3 with two boundary
# lines in its 288-byte header (the layout of host/include/ioct/host/heidelberg_vol_reader.h).
header = bytearray(2048)
header[0:11] = b"HSF-OCT-103"
struct.pack_into("<iii", header, 12, 4, 1, 3)
struct.pack_into("<ddd", header, 24, 0.01, 0.0, 0.004)
struct.pack_into("<ii", header, 48, 2, 2)
struct.pack_into("<i", header, 100, 288)
bscan_header = bytearray(288)
bscan_header[0:10] = b"HSF-BS-103"
struct.pack_into("<ii", bscan_header, 48, 2, 256)
struct.pack_into("<8f", bscan_header, 256, 1.0, 2.0, 3.4e38, 4.0, 2.5, 2.5, 2.5, 2.5)
image = struct.pack("<12f", *[0.0625 * (z + 1) for z in range(3) for _ in range(4)])
write("heidelberg_vol", "tiny.vol", bytes(header) + bytes([7, 0, 0, 0]) + bytes(bscan_header) + image)


# BScanAssembler: records of [uint16 length][ioct.v1.BScan] (proto/ioct/v1/bscan.proto field numbers).
def varint(value):
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def bscan(volume_id, index, count, ascans, samples_per_ascan, payload):
    fields = b"".join(varint(number << 3) + varint(value)
                      for number, value in ((1, volume_id), (2, index), (3, count), (4, ascans),
                                            (5, samples_per_ascan), (6, 1)))
    for number, spacing in ((7, 2.5), (8, 25.0), (9, 3.3)):
        fields += varint(number << 3 | 1) + struct.pack("<d", spacing)
    fields += varint(11 << 3 | 2) + varint(len(payload)) + payload
    return struct.pack("<H", len(fields)) + fields


write("bscan_assembler", "two_volumes.bin",
      b"".join(bscan(v, j, 3, 4, 5, bytes(range(20))) for v in (1, 2) for j in (0, 2, 1)))
write("bscan_assembler", "duplicate_and_stale.bin",
      bscan(5, 0, 2, 2, 2, b"abcd") + bscan(5, 0, 2, 2, 2, b"abcd") + bscan(4, 1, 2, 2, 2, b"abcd"))
