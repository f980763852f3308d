"""Inspire RH56 dexterous hand over RS-485 (its serial protocol) or Modbus TCP (pymodbus).

Serial frames (the RH56 manual)::

    request  EB 90 id len cmd addr_lo addr_hi data… checksum
    reply    90 EB id len cmd addr_lo addr_hi data… checksum

``len`` = len(data) + 3 (cmd and the two address bytes), ``checksum`` = sum(id … data) & 0xFF,
``cmd`` 0x11 reads (its one data byte = the number of bytes wanted) and 0x12 writes (the reply's
data byte is 0x01 on success). Six int16 values (one per actuator) are little-endian at byte
address + 2i; one-byte registers (ERROR, STATUS, TEMP) are at address + i.

Modbus TCP (port 6000): holding registers, actuator i at register address + i (int16, two's
complement); the one-byte registers pack two actuators per register, the lower-numbered one in
the low byte.

Values are device units 0..1000 (1000 = open for positions); −1 in a write leaves that actuator
unchanged. Actuator order: little, ring, middle, index, thumb-bend, thumb-rotate.

Errors: ``ConnectionError`` when the device never answers (bounded: ``timeout`` × (1 +
``retries``)), ``ProtocolError`` when every answer was malformed (bad checksum, wrong echo);
a malformed reply is retried first.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from .base import HAND_DOF, actuator_vector
from .errors import ConnectionError, ProtocolError, require

__all__ = [
    "ANGLE_ACT",
    "ANGLE_SET",
    "ERROR",
    "FORCE_ACT",
    "FORCE_SET",
    "InspireHand",
    "SPEED_SET",
    "STATUS",
    "TEMP",
    "checksum",
    "read_frame",
    "write_frame",
]

# Register addresses (RH56 manual): int16 per actuator ...
ANGLE_SET, FORCE_SET, SPEED_SET, ANGLE_ACT, FORCE_ACT = 1486, 1498, 1522, 1546, 1582
# ... and one byte per actuator
ERROR, STATUS, TEMP = 1606, 1612, 1618

CMD_READ, CMD_WRITE = 0x11, 0x12
REQUEST_HEAD, REPLY_HEAD = b"\xeb\x90", b"\x90\xeb"
N = len(HAND_DOF)


def checksum(body: bytes) -> int:
    """Sum of the bytes from ``id`` through the data, & 0xFF."""
    return sum(body) & 0xFF


def _frame(head: bytes, hand_id: int, cmd: int, addr: int, data: bytes) -> bytes:
    body = bytes([hand_id & 0xFF, len(data) + 3, cmd, addr & 0xFF, (addr >> 8) & 0xFF]) + data
    return head + body + bytes([checksum(body)])


def read_frame(hand_id: int, addr: int, nbytes: int) -> bytes:
    """The request that reads ``nbytes`` bytes from ``addr``."""
    return _frame(REQUEST_HEAD, hand_id, CMD_READ, addr, bytes([nbytes]))


def write_frame(hand_id: int, addr: int, data: bytes) -> bytes:
    """The request that writes ``data`` at ``addr``."""
    return _frame(REQUEST_HEAD, hand_id, CMD_WRITE, addr, data)


def reply_frame(hand_id: int, cmd: int, addr: int, data: bytes) -> bytes:
    """A device's reply (what the hand sends back; used by fakes and tests)."""
    return _frame(REPLY_HEAD, hand_id, cmd, addr, data)


def _int16s(values: Sequence[int]) -> list[int]:
    v = [int(x) for x in np.asarray(values).reshape(-1)]
    if len(v) != N:
        raise ValueError(f"the hand takes {N} values ({', '.join(HAND_DOF)}), got {len(v)}")
    for x in v:
        if not -1 <= x <= 1000:
            raise ValueError(f"device units are 0..1000 (or -1 = unchanged), got {x}")
    return v


# ------------------------------------------------------------------------------- transports
class _Serial:
    """RS-485 transport: one request, one reply, under a lock (the bus is half duplex)."""

    def __init__(self, port: str, baudrate: int, hand_id: int, timeout: float, retries: int):
        serial = require("serial", "pyserial>=3.5")
        try:
            self.io = serial.Serial(port, baudrate=baudrate, timeout=timeout, write_timeout=timeout)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise ConnectionError(
                f"Inspire hand: cannot open {port} ({exc}); check the USB–RS-485 adapter is "
                "plugged in, the port name (ls /dev/ttyUSB*) and that your user is in the dialout "
                "group"
            ) from exc
        self.port, self.hand_id, self.timeout, self.retries = port, hand_id, timeout, retries
        self.lock = threading.Lock()

    def _reply(self, deadline: float) -> bytes | None:
        """One reply frame (without its head) or None when the deadline passed."""
        last = b""
        while time.monotonic() < deadline:
            b = self.io.read(1)
            if not b:
                continue
            if last + b == REPLY_HEAD:
                break
            last = b
        else:
            return None
        head = self._exact(2, deadline)  # id, len
        if head is None:
            return None
        rest = self._exact(head[1] + 1, deadline)  # cmd, addr, data, checksum
        return None if rest is None else head + rest

    def _exact(self, n: int, deadline: float) -> bytes | None:
        buf = b""
        while len(buf) < n and time.monotonic() < deadline:
            buf += self.io.read(n - len(buf))
        return buf if len(buf) == n else None

    def transact(self, request: bytes, cmd: int, addr: int) -> bytes:
        """Send ``request``; the reply's data bytes. Retries bad or missing replies."""
        bad = None
        with self.lock:
            for _ in range(1 + self.retries):
                self.io.reset_input_buffer()
                self.io.write(request)
                self.io.flush()
                r = self._reply(time.monotonic() + self.timeout)
                if r is None:
                    continue
                body, crc = r[:-1], r[-1]
                if checksum(body) != crc:
                    bad = f"bad checksum {crc:#04x} (expected {checksum(body):#04x})"
                    continue
                rid, _ln, rcmd, alo, ahi = body[:5]
                if rid != self.hand_id or rcmd != cmd or alo | (ahi << 8) != addr:
                    bad = f"reply echoes id {rid} cmd {rcmd:#04x} addr {alo | (ahi << 8)}"
                    continue
                return bytes(body[5:])
        if bad is not None:
            raise ProtocolError(
                f"Inspire hand on {self.port}: {bad} after {1 + self.retries} tries; check the "
                "baud rate, the RS-485 A/B wiring and termination, and that only one hand "
                f"answers to id {self.hand_id}"
            )
        raise ConnectionError(
            f"Inspire hand on {self.port}: no answer within {self.timeout} s × "
            f"{1 + self.retries}; check the hand's power (24 V), the RS-485 cable, the baud rate "
            f"and the hand id ({self.hand_id})"
        )

    def read(self, addr: int, nbytes: int) -> bytes:
        data = self.transact(read_frame(self.hand_id, addr, nbytes), CMD_READ, addr)
        if len(data) != nbytes:
            raise ProtocolError(
                f"Inspire hand: read of {nbytes} bytes at {addr} returned {len(data)}"
            )
        return data

    def write(self, addr: int, data: bytes) -> None:
        ack = self.transact(write_frame(self.hand_id, addr, data), CMD_WRITE, addr)
        if ack[:1] != b"\x01":
            raise ProtocolError(f"Inspire hand refused the write at {addr} (ack {ack.hex()})")

    def read_int16(self, addr: int) -> np.ndarray:
        return np.array(struct.unpack(f"<{N}h", self.read(addr, 2 * N)), int)

    def write_int16(self, addr: int, values: Sequence[int]) -> None:
        self.write(addr, struct.pack(f"<{N}h", *values))

    def read_bytes(self, addr: int) -> np.ndarray:
        return np.frombuffer(self.read(addr, N), np.uint8).astype(int)

    def close(self) -> None:
        self.io.close()


class _Modbus:
    """Modbus TCP transport (pymodbus 3.10+ client: ``device_id`` keyword)."""

    def __init__(self, host: str, port: int, hand_id: int, timeout: float, retries: int):
        client = require("pymodbus.client", "pymodbus>=3.10,<4")
        self.host, self.port, self.hand_id = host, port, hand_id
        self.client = client.ModbusTcpClient(host, port=port, timeout=timeout, retries=retries)
        if not self.client.connect():
            raise ConnectionError(
                f"Inspire hand: no Modbus TCP answer at {host}:{port}; check the Ethernet "
                "cable, the hand's IP (factory 192.168.11.210) and that this PC is on its subnet"
            )

    def _check(self, r: Any, what: str):
        if r is None or r.isError():
            raise ProtocolError(f"Inspire hand (Modbus {self.host}:{self.port}) {what}: {r}")
        return r

    def _call(self, fn, *args, **kw):
        from pymodbus.exceptions import ModbusException

        try:
            return fn(*args, device_id=self.hand_id, **kw)
        except ModbusException as exc:
            raise ConnectionError(
                f"Inspire hand (Modbus {self.host}:{self.port}): {exc}; check the cable and IP"
            ) from exc

    def read_int16(self, addr: int) -> np.ndarray:
        r = self._check(self._call(self.client.read_holding_registers, addr, count=N), "read")
        return np.array([v - 0x10000 if v >= 0x8000 else v for v in r.registers], int)

    def write_int16(self, addr: int, values: Sequence[int]) -> None:
        regs = [int(v) & 0xFFFF for v in values]
        self._check(self._call(self.client.write_registers, addr, regs), "write")

    def read_bytes(self, addr: int) -> np.ndarray:
        n = (N + 1) // 2
        r = self._check(self._call(self.client.read_holding_registers, addr, count=n), "read")
        out = []
        for v in r.registers:
            out += [v & 0xFF, (v >> 8) & 0xFF]
        return np.array(out[:N], int)

    def close(self) -> None:
        self.client.close()


# ------------------------------------------------------------------------------- the hand
class InspireHand:
    """An Inspire RH56 hand; build it with ``InspireHand.serial(...)`` or ``.modbus(...)``."""

    def __init__(self, transport: Any):
        self._t = transport

    @classmethod
    def serial(
        cls,
        port: str,
        baudrate: int = 115200,
        hand_id: int = 1,
        *,
        timeout: float = 0.1,
        retries: int = 2,
    ) -> InspireHand:
        """Over RS-485 (a USB adapter at ``port``, e.g. /dev/ttyUSB0)."""
        return cls(_Serial(port, baudrate, hand_id, timeout, retries))

    @classmethod
    def modbus(
        cls, host: str, port: int = 6000, *, hand_id: int = 1, timeout: float = 0.5,
        retries: int = 2,
    ) -> InspireHand:  # fmt: skip
        """Over Modbus TCP (the hand's Ethernet port)."""
        return cls(_Modbus(host, port, hand_id, timeout, retries))

    # -- commands
    def set_actuators(self, values: Sequence[int]) -> None:
        """Target positions, 6 ints 0..1000 (1000 = open; −1 = unchanged)."""
        self._t.write_int16(ANGLE_SET, _int16s(values))

    def set_forces(self, values: Sequence[int]) -> None:
        """Force limits, 6 ints 0..1000 of the actuator's range (−1 = unchanged)."""
        self._t.write_int16(FORCE_SET, _int16s(values))

    def set_speeds(self, values: Sequence[int]) -> None:
        """Speeds, 6 ints 0..1000 of the actuator's maximum (−1 = unchanged)."""
        self._t.write_int16(SPEED_SET, _int16s(values))

    def set_posture(self, posture: Any) -> None:
        """Close (or open) to a grasp's posture: {actuator name: units}, an SDK ``Posture``
        (its ``actuators``) or 6 numbers, device units."""
        self.set_actuators(actuator_vector(posture))

    def open(self) -> None:
        self.set_actuators([1000] * N)

    # -- state
    def actuators(self) -> np.ndarray:
        return self._t.read_int16(ANGLE_ACT)

    def forces(self) -> np.ndarray:
        return self._t.read_int16(FORCE_ACT)

    def errors(self) -> np.ndarray:
        return self._t.read_bytes(ERROR)

    def status(self) -> np.ndarray:
        return self._t.read_bytes(STATUS)

    def temperatures(self) -> np.ndarray:
        """(6,) °C per actuator."""
        return self._t.read_bytes(TEMP)

    def state(self) -> dict:
        """Everything ``multigrasp cell check`` prints."""
        return {
            "actuators": self.actuators().tolist(),
            "forces": self.forces().tolist(),
            "status": self.status().tolist(),
            "errors": self.errors().tolist(),
            "temperatures": self.temperatures().tolist(),
        }

    def close(self) -> None:
        self._t.close()

    def __enter__(self) -> InspireHand:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
