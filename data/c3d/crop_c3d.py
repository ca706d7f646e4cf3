"""Crop an Intel C3D file to frames [start, start + count) at the byte level.

Everything but the frame count is kept byte for byte: the header's first/last
frame words (4, 5), POINT:FRAMES and, when present, TRIAL:ACTUAL_START_FIELD /
ACTUAL_END_FIELD are rewritten, the data section is cut. Intel files only.

    python crop_c3d.py IN.c3d OUT.c3d START COUNT
"""
import struct
import sys


def params(b):
    """(group, name) -> (kind, dims, data offset) of every parameter."""
    start = (b[0] - 1) * 512
    assert b[start + 3] == 84, "Intel files only"
    end = start + b[start + 2] * 512
    groups, items, pos = {}, [], start + 4
    while pos + 2 <= end:
        nlen, gid = abs(struct.unpack("b", b[pos:pos + 1])[0]), struct.unpack("b", b[pos + 1:pos + 2])[0]
        if nlen == 0 or gid == 0:
            break
        name = b[pos + 2:pos + 2 + nlen].decode().upper()
        off = pos + 2 + nlen
        nxt = struct.unpack("<H", b[off:off + 2])[0]
        if gid < 0:
            groups[-gid] = name
        else:
            kind, nd = struct.unpack("b", b[off + 2:off + 3])[0], b[off + 3]
            dims = list(b[off + 4:off + 4 + nd])
            items.append((gid, name, kind, dims, off + 4 + nd))
        if nxt == 0:
            break
        pos = off + nxt
    return {(groups[g], n): (k, d, at) for g, n, k, d, at in items}


def main(src, dst, start, count):
    b = bytearray(open(src, "rb").read())
    p = params(b)
    w = lambda i: struct.unpack("<H", b[2 * (i - 1):2 * i])[0]
    npts, analog, first, last, ds = w(2), w(3), w(4), w(5), w(9)
    scale = struct.unpack("<f", b[12:16])[0]
    fb = (4 * npts + analog) * (4 if scale < 0 else 2)
    assert start + count <= last - first + 1
    b[6:8] = struct.pack("<H", first + start)
    b[8:10] = struct.pack("<H", first + start + count - 1)
    kind, _, at = p[("POINT", "FRAMES")]
    b[at:at + abs(kind)] = struct.pack("<h", count) if kind == 2 else struct.pack("<f", count)
    if ("TRIAL", "ACTUAL_START_FIELD") in p:
        s0 = p[("TRIAL", "ACTUAL_START_FIELD")][2]
        e0 = p[("TRIAL", "ACTUAL_END_FIELD")][2]
        lo, hi = struct.unpack("<HH", b[s0:s0 + 4])
        s = lo + (hi << 16) + start
        e = s + count - 1
        b[s0:s0 + 4] = struct.pack("<HH", s & 0xFFFF, s >> 16)
        b[e0:e0 + 4] = struct.pack("<HH", e & 0xFFFF, e >> 16)
    d = (ds - 1) * 512
    out = b[:d] + b[d + start * fb:d + (start + count) * fb]
    out += bytes(-len(out) % 512)  # whole 512-byte blocks
    open(dst, "wb").write(out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
