"""The end-of-allocation address in an HDF5 superblock, and its repair after a kill.

HDF5 writes the superblock last in a flush. A process killed in the middle of a flush
leaves objects written beyond the superblock's end-of-allocation address (EOA): readers
refuse to follow pointers to them ("addr overflow"), and a writer that opens the file
allocates new space from the stale EOA, on top of them. Raising the EOA to the file size
is what `h5clear --increment` does; it touches nothing else. Superblock versions 0-3
(HDF5 File Format Specification 3.0, section II.A), 8-byte addresses, superblock at byte 0
(sphcli writes no user block).
"""

from __future__ import annotations

import os
import struct

SIGNATURE = b"\x89HDF\r\n\x1a\n"
# version -> byte offset of the end-of-file address field (8-byte offsets)
_EOA_OFFSET = {0: 40, 1: 44, 2: 28, 3: 28}
_M32 = 0xFFFFFFFF


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _M32


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 hashlittle, the checksum of version 2/3 superblocks
    (H5_checksum_lookup3)."""
    n = len(data)
    a = b = c = (0xDEADBEEF + n + initval) & _M32
    i = 0
    while n > 12:
        a = (a + int.from_bytes(data[i:i + 4], "little")) & _M32
        b = (b + int.from_bytes(data[i + 4:i + 8], "little")) & _M32
        c = (c + int.from_bytes(data[i + 8:i + 12], "little")) & _M32
        a = (a - c) & _M32
        a ^= _rot(c, 4)
        c = (c + b) & _M32
        b = (b - a) & _M32
        b ^= _rot(a, 6)
        a = (a + c) & _M32
        c = (c - b) & _M32
        c ^= _rot(b, 8)
        b = (b + a) & _M32
        a = (a - c) & _M32
        a ^= _rot(c, 16)
        c = (c + b) & _M32
        b = (b - a) & _M32
        b ^= _rot(a, 19)
        a = (a + c) & _M32
        c = (c - b) & _M32
        c ^= _rot(b, 4)
        b = (b + a) & _M32
        n -= 12
        i += 12
    if n == 0:
        return c
    tail = data[i:i + n] + bytes(12 - n)
    a = (a + int.from_bytes(tail[0:4], "little")) & _M32
    b = (b + int.from_bytes(tail[4:8], "little")) & _M32
    c = (c + int.from_bytes(tail[8:12], "little")) & _M32
    c ^= b
    c = (c - _rot(b, 14)) & _M32
    a ^= c
    a = (a - _rot(c, 11)) & _M32
    b ^= a
    b = (b - _rot(a, 25)) & _M32
    c ^= b
    c = (c - _rot(b, 16)) & _M32
    a ^= c
    a = (a - _rot(c, 4)) & _M32
    b ^= a
    b = (b - _rot(a, 14)) & _M32
    c ^= b
    c = (c - _rot(b, 24)) & _M32
    return c


def read_eoa(path: str | os.PathLike) -> tuple[int, int] | None:
    """(superblock version, EOA) of an HDF5 file sphcli can patch, else None."""
    with open(path, "rb") as fh:
        return _read_eoa(fh.read(48))


def _read_eoa(head: bytes) -> tuple[int, int] | None:
    if len(head) < 48 or head[:8] != SIGNATURE or head[8] not in _EOA_OFFSET:
        return None
    version = head[8]
    if version >= 2 and head[9] != 8:  # size of offsets
        return None
    if version < 2 and head[13] != 8:
        return None
    off = _EOA_OFFSET[version]
    return version, struct.unpack("<Q", head[off:off + 8])[0]


def raise_eoa_to_file_size(fh) -> bool:
    """If the superblock's EOA lies before the end of the file (a kill during a flush),
    move it to the end. `fh`: the file opened for reading and writing (binary). Returns
    True if the file was changed."""
    return _set_eoa_to_file_size(fh, lower=False)


def match_eoa_to_file_size(path: str | os.PathLike) -> bool:
    """raise_eoa_to_file_size, and for a truncated copy (EOA beyond the end) lower the EOA
    to the end, so that HDF5 opens it and whatever lies before the cut can be read."""
    with open(path, "r+b") as fh:
        return _set_eoa_to_file_size(fh, lower=True)


def _set_eoa_to_file_size(fh, lower: bool) -> bool:
    fh.seek(0)
    head = bytearray(fh.read(48))
    found = _read_eoa(bytes(head))
    if found is None:
        return False
    version, eoa = found
    size = os.fstat(fh.fileno()).st_size
    if eoa == size or (eoa > size and not lower):
        return False
    off = _EOA_OFFSET[version]
    head[off:off + 8] = struct.pack("<Q", size)
    if version >= 2:
        head[44:48] = struct.pack("<I", lookup3(bytes(head[:44])))
    fh.seek(0)
    fh.write(head)
    fh.flush()
    os.fsync(fh.fileno())
    return True
