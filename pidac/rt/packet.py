"""The binary packet format between the plant server and the controller client (version 1).

Every packet is one UDP datagram, little-endian, laid out as::

    offset size  field
    0      4     magic      b"PDAC"
    4      1     version    1 (a receiver rejects any other)
    5      1     kind       1 HELLO, 2 STATE, 3 COMMAND, 4 BYE
    6      1     n          joints in the body (1..64); 0 for HELLO and BYE
    7      1     mode       COMMAND: 0 torque, 1 zero torque, 2 brake; STATE: status bits
                            (1 lockstep, 2 braked, 4 watchdog fired, 8 plant diverged); 0 otherwise
    8      4     session    server session id (a fresh random number per plant start); 0 in HELLO
    12     4     seq        STATE: plant sample index k; COMMAND: the k of the STATE it answers
    16     8     t          plant time k·T [s] (float64)
    24     8     stamp      sender's monotonic clock at sending [ns] (uint64)
    32     8n    values     STATE: true joint angles θ(kT) [rad]; COMMAND: torques τ [N m]
    ..     16    counters   STATE only: commands missing, late, duplicated (uint32 each, counted
                            by the server since the session began), and the lag of the command
                            for sample k-1 after the server's tick [ns] (int32, -1: none)
    end-4  4     crc        zlib.crc32 of every byte before it (uint32)

Sizes: HELLO/BYE 36 bytes; STATE 68 and COMMAND 52 bytes for n = 2.

:func:`decode` checks, in this order, the length, magic, version, kind, n, length for that
kind and n, CRC, a finite t, and (COMMAND) finite torques, and raises :class:`PacketError`
naming the first problem. Angles in a STATE may be non-finite (a diverged plant says so; the
controller flags it as a bad reading).
"""
from __future__ import annotations

import math
import struct
import zlib
from typing import NamedTuple

import numpy as np

__all__ = [
    "BYE",
    "COMMAND",
    "HELLO",
    "MAGIC",
    "MAX_JOINTS",
    "MODE_BRAKE",
    "MODE_TORQUE",
    "MODE_ZERO",
    "STATE",
    "ST_BRAKED",
    "ST_DIVERGED",
    "ST_LOCKSTEP",
    "ST_WATCHDOG",
    "VERSION",
    "Packet",
    "PacketError",
    "decode",
    "encode",
    "size",
]

MAGIC = b"PDAC"
VERSION = 1
HELLO, STATE, COMMAND, BYE = 1, 2, 3, 4
KIND_NAMES = {HELLO: "HELLO", STATE: "STATE", COMMAND: "COMMAND", BYE: "BYE"}
MODE_TORQUE, MODE_ZERO, MODE_BRAKE = 0, 1, 2
ST_LOCKSTEP, ST_BRAKED, ST_WATCHDOG, ST_DIVERGED = 1, 2, 4, 8
MAX_JOINTS = 64

_HEAD = struct.Struct("<4sBBBBIIdQ")      # 32 bytes
_COUNTERS = struct.Struct("<IIIi")        # 16 bytes
_CRC = struct.Struct("<I")
_U32 = 0xFFFFFFFF


class PacketError(ValueError):
    """A datagram that is not a valid packet; the message names the first problem found."""


class Packet(NamedTuple):
    """A decoded packet. ``values``: angles [rad] (STATE) or torques [N m] (COMMAND), (n,)."""
    kind: int
    mode: int
    session: int
    seq: int
    t: float
    stamp: int
    values: np.ndarray
    missing: int = 0
    late: int = 0
    duplicated: int = 0
    lag_ns: int = -1


def size(kind: int, n: int) -> int:
    """Length in bytes of a packet of ``kind`` with ``n`` joints."""
    body = 8 * n + (_COUNTERS.size if kind == STATE else 0) if kind in (STATE, COMMAND) else 0
    return _HEAD.size + body + _CRC.size


def encode(kind: int, *, session: int = 0, seq: int = 0, t: float = 0.0, stamp: int = 0,
           values=(), mode: int = 0, missing: int = 0, late: int = 0, duplicated: int = 0,
           lag_ns: int = -1) -> bytes:
    """One packet as bytes (layout in the module docstring)."""
    if kind not in KIND_NAMES:
        raise PacketError(f"cannot encode unknown kind {kind}")
    vals = np.ascontiguousarray(values, dtype="<f8") if kind in (STATE, COMMAND) else np.zeros(0)
    n = vals.size
    if kind in (STATE, COMMAND) and not 1 <= n <= MAX_JOINTS:
        raise PacketError(f"{KIND_NAMES[kind]} needs 1..{MAX_JOINTS} values, got {n}")
    parts = [_HEAD.pack(MAGIC, VERSION, kind, n, mode, session & _U32, seq & _U32, float(t),
                        stamp & 0xFFFFFFFFFFFFFFFF), vals.tobytes()]
    if kind == STATE:
        lag = max(-1, min(int(lag_ns), 2**31 - 1))
        parts.append(_COUNTERS.pack(missing & _U32, late & _U32, duplicated & _U32, lag))
    body = b"".join(parts)
    return body + _CRC.pack(zlib.crc32(body))


def decode(data, expect_n: int | None = None) -> Packet:
    """Validate and decode one datagram; raises :class:`PacketError` with the reason.

    ``expect_n``: the number of joints this end drives; a STATE or COMMAND with another n is
    rejected.
    """
    m = len(data)
    if m < _HEAD.size + _CRC.size:
        raise PacketError(f"too short: {m} bytes (the smallest packet has {_HEAD.size + _CRC.size})")
    magic, ver, kind, n, mode, session, seq, t, stamp = _HEAD.unpack_from(data, 0)
    if magic != MAGIC:
        raise PacketError(f"bad magic {bytes(magic)!r} (expected {MAGIC!r})")
    if ver != VERSION:
        raise PacketError(f"unsupported version {ver} (this end speaks version {VERSION})")
    if kind not in KIND_NAMES:
        raise PacketError(f"unknown kind {kind}")
    name = KIND_NAMES[kind]
    if kind in (STATE, COMMAND):
        if not 1 <= n <= MAX_JOINTS:
            raise PacketError(f"{name} with n = {n} joints (must be 1..{MAX_JOINTS})")
        if expect_n is not None and n != expect_n:
            raise PacketError(f"{name} for {n} joints, this end drives {expect_n}")
    elif n != 0:
        raise PacketError(f"{name} with n = {n} (must be 0)")
    want = size(kind, n)
    if m != want:
        raise PacketError(f"length {m} bytes does not match a {name} with n = {n} ({want} bytes)")
    (crc,) = _CRC.unpack_from(data, m - _CRC.size)
    calc = zlib.crc32(memoryview(data)[:m - _CRC.size])
    if crc != calc:
        raise PacketError(f"CRC mismatch (packet says 0x{crc:08x}, contents give 0x{calc:08x})")
    if not math.isfinite(t):
        raise PacketError(f"{name} with non-finite time t = {t}")
    vals = np.frombuffer(data, dtype="<f8", count=n, offset=_HEAD.size).astype(float)
    if kind == COMMAND:
        if mode not in (MODE_TORQUE, MODE_ZERO, MODE_BRAKE):
            raise PacketError(f"COMMAND with unknown mode {mode}")
        if not np.all(np.isfinite(vals)):
            raise PacketError("COMMAND with a non-finite torque")
    if kind == STATE:
        miss, late, dup, lag = _COUNTERS.unpack_from(data, _HEAD.size + 8 * n)
        return Packet(kind, mode, session, seq, t, stamp, vals, miss, late, dup, lag)
    return Packet(kind, mode, session, seq, t, stamp, vals)
