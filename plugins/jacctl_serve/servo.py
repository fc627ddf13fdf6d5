"""A Dynamixel X-series servo's control table and how it answers instructions.

Addresses and defaults follow the XC330-T288 control table as orca-core's Dynamixel client
names them (``orca_core/hardware/dynamixel_client.py``): EEPROM below 64 (writable only
with torque off, like the real servo, which answers an access error otherwise), RAM from
64, read-only present values from 120. The plant fills the present values
(:meth:`Servo.refresh` through a callback) just before a read is answered, and learns of
writes through ``on_write``.
"""

from __future__ import annotations

from . import protocol as P

SIZE = 700  # the XC330 table with its indirect area ends at 661

# address: (size, default) of the registers with a non-zero default
XC330 = {
    0: (2, 1220),    # model number: XC330-T288-T
    6: (1, 52),      # firmware version (fast sync read needs >= 46)
    8: (1, 3),       # baud rate: 1 Mbps
    9: (1, 250),     # return delay: 500 us (factory)
    11: (1, 3),      # operating mode: position
    12: (1, 255),    # secondary id: off
    13: (1, 2),      # protocol 2.0
    24: (4, 10),     # moving threshold (0.229 rpm)
    31: (1, 70),     # temperature limit (C)
    32: (2, 70),     # max voltage (0.1 V)
    34: (2, 35),     # min voltage
    36: (2, 885),    # PWM limit
    38: (2, 910),    # current limit (mA)
    40: (4, 32767),  # acceleration limit
    44: (4, 320),    # velocity limit (0.229 rpm)
    48: (4, 4095),   # max position limit
    60: (1, 3),      # startup configuration
    63: (1, 0x34),   # shutdown mask
    68: (1, 2),      # status return level: answer everything
    76: (2, 1600),   # velocity I gain
    78: (2, 180),    # velocity P gain
    84: (2, 400),    # position P gain
    100: (2, 885),   # goal PWM
    102: (2, 910),   # goal current
    144: (2, 50),    # present input voltage (0.1 V)
    146: (1, 30),    # present temperature (C)
}
EEPROM_END = 64
TORQUE_ENABLE, HARDWARE_ERROR = 64, 70
READ_ONLY = [(0, 7), (70, 71), (120, 148)]  # [start, end) ranges


class Servo:
    """One servo: an id, a control table, and the instruction semantics of one device."""

    def __init__(self, dxl_id: int, model: int = 1220, on_write=None, refresh=None):
        self.id = dxl_id
        self.table = bytearray(SIZE)
        self.on_write, self.refresh = on_write, refresh
        self.registered: tuple[int, bytes] | None = None
        self.defaults = dict(XC330)
        self.defaults[0] = (2, model)
        self.reset(eeprom=True)
        self.table[7] = dxl_id

    def reset(self, eeprom: bool = False) -> None:
        """Power-on values: RAM always, EEPROM too on ``eeprom`` (a factory state)."""
        lo = 0 if eeprom else EEPROM_END
        keep = bytes(self.table[7:8])
        self.table[lo:] = bytes(SIZE - lo)
        for addr, (n, v) in self.defaults.items():
            if addr >= lo:
                self.table[addr:addr + n] = P.u(v, n)
        if eeprom:
            self.table[7:8] = keep

    def get(self, addr: int, n: int) -> int:
        return int.from_bytes(self.table[addr:addr + n], "little", signed=True)

    @property
    def torque(self) -> bool:
        return bool(self.table[TORQUE_ENABLE])

    def error_byte(self) -> int:
        return P.ALERT if self.table[HARDWARE_ERROR] else 0

    def read(self, addr: int, n: int) -> tuple[int, bytes]:
        if n < 1 or addr + n > SIZE:
            return P.ERR_ACCESS, b""
        if self.refresh is not None:
            self.refresh(self)
        return 0, bytes(self.table[addr:addr + n])

    def write(self, addr: int, data: bytes) -> int:
        """Write ``data`` at ``addr``: 0, or the error number the servo answers with."""
        n = len(data)
        if n < 1 or addr + n > SIZE:
            return P.ERR_ACCESS
        if any(addr < e and addr + n > s for s, e in READ_ONLY):
            return P.ERR_ACCESS
        if addr < EEPROM_END and self.torque:
            return P.ERR_ACCESS  # EEPROM is locked while torque is on
        if addr <= TORQUE_ENABLE < addr + n and data[TORQUE_ENABLE - addr] > 1:
            return P.ERR_RANGE
        self.table[addr:addr + n] = data
        if self.on_write is not None:
            self.on_write(self, addr, n)
        return 0

    def reboot(self) -> None:
        self.reset()
        if self.on_write is not None:
            self.on_write(self, EEPROM_END, SIZE - EEPROM_END)
