"""The Dynamixel bus behind a pseudo-terminal: instruction packets in, status packets out.

:class:`Bus` answers what a chain of Protocol 2.0 servos answers: ping (one id or
broadcast), read, write, reg write / action, reboot, factory reset, sync read, fast sync
read, sync write, bulk read, fast bulk read and bulk write. Broadcast instructions that
read make every addressed servo answer in turn (sync / bulk read), or one packet with a
block per servo (the fast forms: ``ERR ID DATA CRC`` per servo, each CRC the running
CRC of the packet so far, the last one the packet's own). A packet with a bad CRC is
answered with the CRC error by the servo it names; a broadcast one is dropped.

Faults (:class:`Faults`) act on the answers, as a bad cable or a dead servo would: ids
that stop answering, corrupted or truncated status packets, the port closing.
"""

from __future__ import annotations

import os
import random
import select
import termios
import threading
import time
import tty
from dataclasses import dataclass, field

from . import protocol as P
from .servo import Servo


@dataclass
class Faults:
    """What goes wrong on the bus, from which time (s since the bus started)."""

    silent: dict[int, float] = field(default_factory=dict)  # servo id -> from time
    corrupt: float = 0.0        # fraction of status packets with one byte flipped
    truncate: float = 0.0       # fraction of status packets cut short
    garble_from: float = 0.0    # corruption / truncation start time (s)
    unplug_at: float = -1.0     # the port closes at this time; -1 never
    seed: int = 0


class Bus:
    """Servos by id, and the instruction dispatch of a Protocol 2.0 chain."""

    def __init__(self, servos: list[Servo], faults: Faults | None = None, log=None):
        self.servos = {s.id: s for s in servos}
        self.faults = faults or Faults()
        self.rng = random.Random(self.faults.seed)
        self.t0 = time.monotonic()
        self.counts = dict(packets=0, answers=0, crc_errors=0, silent=0, corrupted=0,
                           truncated=0)
        self.insts: dict[int, int] = {}
        self.log = log

    # ---------------------------------------------------------------- faults
    def now(self) -> float:
        return time.monotonic() - self.t0

    def _answers(self, dxl_id: int) -> bool:
        t = self.faults.silent.get(dxl_id)
        if t is not None and self.now() >= t:
            self.counts["silent"] += 1
            return False
        return dxl_id in self.servos

    def _garble(self, pkt: bytes) -> bytes:
        f = self.faults
        if not (f.corrupt or f.truncate) or self.now() < f.garble_from:
            return pkt
        u = self.rng.random()
        if u < f.corrupt:
            i = self.rng.randrange(7, len(pkt))
            pkt = pkt[:i] + bytes([pkt[i] ^ (1 << self.rng.randrange(8))]) + pkt[i + 1:]
            self.counts["corrupted"] += 1
        elif u < f.corrupt + f.truncate:
            pkt = pkt[:self.rng.randrange(1, len(pkt))]
            self.counts["truncated"] += 1
        return pkt

    # -------------------------------------------------------------- dispatch
    def handle(self, pkt: P.Packet) -> bytes:
        """The bytes the chain sends back for one instruction packet."""
        self.counts["packets"] += 1
        self.insts[pkt.inst] = self.insts.get(pkt.inst, 0) + 1
        if not pkt.crc_ok:
            self.counts["crc_errors"] += 1
            if pkt.id != P.BROADCAST and self._answers(pkt.id):
                return self._status(self.servos[pkt.id], P.ERR_CRC)
            return b""
        fn = self.BROADCAST.get(pkt.inst) if pkt.id == P.BROADCAST else None
        if fn is not None:
            return fn(self, pkt.params)
        if pkt.id == P.BROADCAST:
            for s in self.servos.values():  # broadcast write etc.: no answer
                self._unicast(s, pkt.inst, pkt.params)
            return b""
        if not self._answers(pkt.id):
            return b""
        servo = self.servos[pkt.id]
        err, params = self._unicast(servo, pkt.inst, pkt.params)
        return self._status(servo, err, params)

    def _status(self, servo: Servo, err: int, params: bytes = b"") -> bytes:
        self.counts["answers"] += 1
        return self._garble(P.status(servo.id, err | servo.error_byte(), params))

    def _unicast(self, s: Servo, inst: int, p: bytes) -> tuple[int, bytes]:
        if inst == P.PING:
            return 0, s.table[0:2] + s.table[6:7]
        if inst == P.READ:
            if len(p) != 4:
                return P.ERR_LENGTH, b""
            return s.read(p[0] | p[1] << 8, p[2] | p[3] << 8)
        if inst == P.WRITE:
            if len(p) < 3:
                return P.ERR_LENGTH, b""
            return s.write(p[0] | p[1] << 8, p[2:]), b""
        if inst == P.REG_WRITE:
            if len(p) < 3:
                return P.ERR_LENGTH, b""
            s.registered = (p[0] | p[1] << 8, bytes(p[2:]))
            s.table[69] = 1
            return 0, b""
        if inst == P.ACTION:
            if s.registered is None:
                return P.ERR_INSTRUCTION, b""
            (addr, data), s.registered = s.registered, None
            s.table[69] = 0
            return s.write(addr, data), b""
        if inst == P.REBOOT:
            s.reboot()
            return 0, b""
        if inst == P.FACTORY_RESET:
            if s.torque:
                return P.ERR_ACCESS, b""
            s.reset(eeprom=True)
            return 0, b""
        return P.ERR_INSTRUCTION, b""

    # broadcast forms that read
    def _ping_all(self, p: bytes) -> bytes:
        return b"".join(self._status(s, 0, s.table[0:2] + s.table[6:7])
                        for i, s in sorted(self.servos.items()) if self._answers(i))

    def _sync_read(self, p: bytes, fast: bool = False) -> bytes:
        if len(p) < 5:
            return b""
        addr, n = p[0] | p[1] << 8, p[2] | p[3] << 8
        ids = list(p[4:])
        if not fast:
            out = b""
            for i in ids:
                if self._answers(i):
                    err, data = self.servos[i].read(addr, n)
                    out += self._status(self.servos[i], err, data)
            return out
        return self._fast(ids, [(addr, n)] * len(ids))

    def _bulk_read(self, p: bytes, fast: bool = False) -> bytes:
        items = [(p[k], p[k + 1] | p[k + 2] << 8, p[k + 3] | p[k + 4] << 8)
                 for k in range(0, len(p) - 4, 5)]
        if fast:
            return self._fast([i for i, _, _ in items], [(a, n) for _, a, n in items])
        out = b""
        for i, a, n in items:
            if self._answers(i):
                err, data = self.servos[i].read(a, n)
                out += self._status(self.servos[i], err, data)
        return out

    def _fast(self, ids, spans) -> bytes:
        """One status packet for all: a servo that does not answer breaks the chain (the
        ones after it never get their turn), as on the real bus."""
        blocks = []
        for i, (a, n) in zip(ids, spans):
            if not self._answers(i):
                break
            err, data = self.servos[i].read(a, n)
            blocks.append((i, err | self.servos[i].error_byte(), data))
        if len(blocks) < len(ids):
            return b""  # the packet is never completed: the host times out
        body = bytearray()
        total = 1 + sum(len(d) + 4 for _, _, d in blocks)
        head = P.HEADER + bytes([P.BROADCAST, total & 0xFF, total >> 8, P.STATUS])
        for k, (i, err, data) in enumerate(blocks):
            body += bytes([err, i]) + data
            crc = P.crc16(head + body)
            body += bytes([crc & 0xFF, crc >> 8])
        self.counts["answers"] += 1
        return self._garble(bytes(head + body))

    def _sync_write(self, p: bytes) -> bytes:
        if len(p) < 4:
            return b""
        addr, n = p[0] | p[1] << 8, p[2] | p[3] << 8
        for k in range(4, len(p) - n, n + 1):
            s = self.servos.get(p[k])
            if s is not None and self._answers(p[k]):
                s.write(addr, p[k + 1:k + 1 + n])
        return b""

    def _bulk_write(self, p: bytes) -> bytes:
        k = 0
        while k + 5 <= len(p):
            i, a, n = p[k], p[k + 1] | p[k + 2] << 8, p[k + 3] | p[k + 4] << 8
            s = self.servos.get(i)
            if s is not None and self._answers(i):
                s.write(a, p[k + 5:k + 5 + n])
            k += 5 + n
        return b""

    BROADCAST = {
        P.PING: _ping_all,
        P.SYNC_READ: _sync_read,
        P.FAST_SYNC_READ: lambda self, p: self._sync_read(p, fast=True),
        P.BULK_READ: _bulk_read,
        P.FAST_BULK_READ: lambda self, p: self._bulk_read(p, fast=True),
        P.SYNC_WRITE: _sync_write,
        P.BULK_WRITE: _bulk_write,
    }


#: the bus thread's niceness, tried (it needs privileges; with the kernel's autogroups it only
#: reorders this session's own threads): a servo answers within the SDK's ~34 ms timeout
BUS_NICE = -10


def _priority(nice: int) -> None:
    """Set this thread's niceness on Linux, best effort."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
    except (AttributeError, OSError):
        pass


class PtyPort:
    """The bus on a pseudo-terminal: the slave's path is the serial port a host opens.

    The slave end stays open here too, so a host may close and reopen the port (``jacctl
    check`` then ``jacctl run``) without the master seeing a hang-up. ``lock`` is held
    while an instruction is answered (the plant's state is read under it)."""

    def __init__(self, bus: Bus, lock: threading.Lock):
        self.bus, self.lock = bus, lock
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        attrs = termios.tcgetattr(self.slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self.slave, termios.TCSANOW, attrs)
        self.path = os.ttyname(self.slave)
        self.parser = P.Parser()
        self.closed = threading.Event()
        self.thread = threading.Thread(target=self._run, name="dxl-bus", daemon=True)
        self.served_s: list[float] = []  # answer time per instruction (s), last 1000

    def start(self) -> None:
        self.thread.start()

    def _run(self) -> None:
        _priority(BUS_NICE)
        while not self.closed.is_set():
            if self.bus.faults.unplug_at >= 0 and self.bus.now() >= self.bus.faults.unplug_at:
                self.close()
                return
            r, _, _ = select.select([self.master], [], [], 0.05)
            if not r:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                continue
            t0 = time.perf_counter()
            out = b""
            for pkt in self.parser.feed(data):
                with self.lock:
                    out += self.bus.handle(pkt)
            if out:
                try:
                    os.write(self.master, out)
                except OSError:
                    pass
            self.served_s.append(time.perf_counter() - t0)
            del self.served_s[:-1000]

    def close(self) -> None:
        """The cable pulled: both ends close, the host's next read or write fails."""
        self.closed.set()
        if self.thread.is_alive() and self.thread is not threading.current_thread():
            self.thread.join(1.0)  # never leave it selecting on fd numbers a new pty reuses
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
