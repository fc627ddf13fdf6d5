"""Dynamixel Protocol 2.0 framing: CRC-16, byte stuffing, instruction and status packets.

Packet (ROBOTIS e-manual, "Protocol 2.0")::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM ... | CRC_L CRC_H

``LEN`` counts the bytes after it (instruction, parameters, CRC). A status packet's
instruction is ``0x55`` and its first parameter is the error byte (bit 7: alert, low bits:
an error number). The CRC is CRC-16/BUYPASS: polynomial 0x8005, initial value 0, no bit
reflection, over every byte from the header to the last parameter (after stuffing).
Stuffing: wherever ``FF FF FD`` appears after the header, an extra ``FD`` follows it.
"""

from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST = 0xFE
STATUS = 0x55

PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET, REBOOT, CLEAR = 1, 2, 3, 4, 5, 6, 8, 0x10
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A

# error numbers of the status packet's error byte (low 7 bits); bit 7 is the alert flag
ERR_RESULT, ERR_INSTRUCTION, ERR_CRC, ERR_RANGE, ERR_LENGTH, ERR_LIMIT, ERR_ACCESS = range(1, 8)
ALERT = 0x80


def _table() -> list[int]:
    """CRC-16 table for polynomial 0x8005, MSB first."""
    out = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        out.append(c & 0xFFFF)
    return out


_CRC = _table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """CRC-16 of ``data`` (continuing from ``crc``)."""
    for b in data:
        crc = ((crc << 8) ^ _CRC[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert ``FD`` after every ``FF FF FD`` in the bytes after the length field."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if (body[i] == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF
                and i + 1 < len(body) and body[i + 1] == 0xFD):
            i += 1
        i += 1
    return bytes(out)


def packet(dxl_id: int, inst: int, params: bytes = b"", stuffed: bool = True) -> bytes:
    """One framed packet: header, id, length, instruction, (stuffed) params, CRC."""
    body = bytes([inst]) + bytes(params)
    if stuffed:
        body = stuff(body)
    n = len(body) + 2
    head = HEADER + bytes([dxl_id, n & 0xFF, n >> 8])
    crc = crc16(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


def status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    return packet(dxl_id, STATUS, bytes([error]) + bytes(params))


@dataclass
class Packet:
    """A received packet: id, instruction, unstuffed parameters; ``crc_ok`` False for a
    packet whose CRC does not match (a servo answers it with ``ERR_CRC``)."""

    id: int
    inst: int
    params: bytes
    crc_ok: bool = True


class Parser:
    """Reassembles packets from a byte stream (bytes may arrive in any pieces)."""

    MAX_LEN = 1024

    def __init__(self):
        self.buf = bytearray()

    def feed(self, data: bytes) -> list[Packet]:
        self.buf += data
        out = []
        while True:
            i = self.buf.find(HEADER[:3])
            if i < 0:
                del self.buf[:max(0, len(self.buf) - 2)]  # keep a header's possible start
                return out
            del self.buf[:i]
            if len(self.buf) < 7:
                return out
            if self.buf[3] != 0:  # FF FF FD FD is a stuffed byte, not a header
                del self.buf[:1]
                continue
            n = self.buf[5] | self.buf[6] << 8
            if n < 3 or n > self.MAX_LEN:
                del self.buf[:1]
                continue
            if len(self.buf) < 7 + n:
                return out
            raw = bytes(self.buf[:7 + n])
            del self.buf[:7 + n]
            crc = raw[-2] | raw[-1] << 8
            body = unstuff(raw[7:-2])
            out.append(Packet(raw[4], body[0], body[1:], crc16(raw[:-2]) == crc))


def u(value: int, size: int) -> bytes:
    """Little-endian two's complement of ``value`` in ``size`` bytes."""
    return (int(value) & ((1 << (8 * size)) - 1)).to_bytes(size, "little")


def s(data: bytes) -> int:
    """Signed little-endian integer."""
    return int.from_bytes(data, "little", signed=True)
