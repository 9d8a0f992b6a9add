"""The packet format (pidac.rt.packet): layout by hand, round trips, every malformed case rejected
with its reason, and a live server that survives garbage."""
from __future__ import annotations

import socket
import struct
import time
import zlib

import numpy as np
import pytest

from pidac.rt import packet as pk


def test_sizes_follow_the_documented_layout():
    # header 32 + 8 per joint + 16 counters (STATE) + 4 CRC
    assert pk.size(pk.STATE, 2) == 32 + 16 + 16 + 4 == 68
    assert pk.size(pk.COMMAND, 2) == 32 + 16 + 4 == 52
    assert pk.size(pk.HELLO, 0) == pk.size(pk.BYE, 0) == 36
    assert len(pk.encode(pk.STATE, values=[0.0] * 7)) == pk.size(pk.STATE, 7)


def test_state_layout_decoded_by_hand():
    b = pk.encode(pk.STATE, session=0xDEADBEEF, seq=12345, t=24.69, stamp=987654321,
                  values=[0.25, -1.5], mode=pk.ST_BRAKED, missing=3, late=2, duplicated=1, lag_ns=-1)
    magic, ver, kind, n, mode, sess, seq, t, stamp = struct.unpack_from("<4sBBBBIIdQ", b, 0)
    assert (magic, ver, kind, n, mode, sess, seq, t, stamp) == (
        b"PDAC", 1, 2, 2, 2, 0xDEADBEEF, 12345, 24.69, 987654321)
    assert struct.unpack_from("<2d", b, 32) == (0.25, -1.5)
    assert struct.unpack_from("<IIIi", b, 48) == (3, 2, 1, -1)
    assert struct.unpack_from("<I", b, 64)[0] == zlib.crc32(b[:64])


def test_round_trip_of_every_kind():
    for kind in (pk.HELLO, pk.BYE):
        p = pk.decode(pk.encode(kind))
        assert p.kind == kind and p.values.size == 0
    c = pk.decode(pk.encode(pk.COMMAND, session=7, seq=9, t=0.018, stamp=5, values=[1.0, -2.0],
                            mode=pk.MODE_BRAKE), expect_n=2)
    assert (c.kind, c.session, c.seq, c.t, c.stamp, c.mode) == (pk.COMMAND, 7, 9, 0.018, 5, pk.MODE_BRAKE)
    assert c.values.tolist() == [1.0, -2.0]
    s = pk.decode(pk.encode(pk.STATE, seq=4, t=0.008, values=[np.nan, 3.0], lag_ns=123456))
    assert np.isnan(s.values[0]) and s.values[1] == 3.0 and s.lag_ns == 123456   # NaN angles pass


def _with_crc(body: bytes) -> bytes:
    return body + struct.pack("<I", zlib.crc32(body))


GOOD = pk.encode(pk.COMMAND, session=1, seq=2, t=0.004, values=[0.5, 0.5])


@pytest.mark.parametrize("data, reason", [
    (b"", "too short"),
    (GOOD[:20], "too short"),
    (_with_crc(b"XDAC" + GOOD[4:-4]), "bad magic"),
    (_with_crc(GOOD[:4] + bytes([2]) + GOOD[5:-4]), "unsupported version 2"),
    (_with_crc(GOOD[:5] + bytes([9]) + GOOD[6:-4]), "unknown kind 9"),
    (_with_crc(GOOD[:6] + bytes([0]) + GOOD[7:-4]), "n = 0 joints"),
    (_with_crc(GOOD[:6] + bytes([3]) + GOOD[7:-4]), "does not match"),
    (GOOD[:-4] + b"\0\0\0\0", "CRC mismatch"),
    (GOOD + b"\0", "does not match"),
    (_with_crc(GOOD[:7] + bytes([7]) + GOOD[8:-4]), "unknown mode 7"),
    (_with_crc(pk.encode(pk.COMMAND, values=[0.0, 0.0])[:32] + struct.pack("<2d", np.inf, 0.0)),
     "non-finite torque"),
    (_with_crc(pk.encode(pk.STATE, values=[0.0, 0.0])[:16] + struct.pack("<d", np.nan)
               + pk.encode(pk.STATE, values=[0.0, 0.0])[24:-4]), "non-finite time"),
    (_with_crc(pk.encode(pk.HELLO)[:6] + bytes([2]) + pk.encode(pk.HELLO)[7:-4]), "HELLO with n = 2"),
])
def test_malformed_packets_are_rejected_with_a_reason(data, reason):
    with pytest.raises(pk.PacketError, match=reason):
        pk.decode(data)


def test_wrong_joint_count_is_rejected():
    with pytest.raises(pk.PacketError, match="for 3 joints, this end drives 2"):
        pk.decode(pk.encode(pk.STATE, values=[0.0] * 3), expect_n=2)


def test_every_single_bit_flip_is_caught():
    # CRC-32 detects every single-bit error; whichever check fires first, none decodes
    for i in range(len(GOOD) * 8):
        b = bytearray(GOOD)
        b[i // 8] ^= 1 << (i % 8)
        with pytest.raises(pk.PacketError):
            pk.decode(bytes(b))


def test_a_live_server_counts_garbage_and_keeps_serving(sc):
    from pidac.rt.local import LocalServer
    from pidac.rt.server import ServerOptions
    with LocalServer(sc, ServerOptions(lockstep=True, max_sessions=1, idle_exit=20.0, session_idle=0.5)) as srv:
        c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        c.settimeout(5.0)
        c.connect(srv.address)
        c.send(b"not a packet")                             # outside a session
        c.send(pk.encode(pk.HELLO))
        s0 = pk.decode(c.recv(100))
        for bad in (b"\0" * 52, GOOD[:-4] + b"\1\2\3\4", pk.encode(pk.STATE, values=[0.0, 0.0]),
                    pk.encode(pk.COMMAND, session=s0.session, seq=5, values=[0.0, 0.0])):
            c.send(bad)
        c.send(pk.encode(pk.COMMAND, session=s0.session, seq=0, values=[0.0, 0.0]))
        s1 = pk.decode(c.recv(100))
        c.send(pk.encode(pk.BYE))
        c.close()
        deadline = time.monotonic() + 10
        while srv._p.is_alive() and time.monotonic() < deadline:
            time.sleep(0.05)
    assert (s0.seq, s1.seq, s1.session) == (0, 1, s0.session)
    bad = srv.sessions[0]["malformed"]
    assert sum(bad.values()) == 4, bad
    assert any("CRC mismatch" in k for k in bad) and any("bad magic" in k for k in bad)
    assert any("not yet sent" in k for k in bad) and any("not a command" in k for k in bad)
