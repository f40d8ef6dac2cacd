"""An emulated Dynamixel bus on a pseudo-terminal, answering protocol 1.0 and 2.0 packets.

Tests open `bus.port` with the real dynamixel-sdk, so every byte goes through a
real serial path. Each servo is a control-table model (AX-12A/AX-18A on
protocol 1.0, XL430/XM430 on 2.0) that answers ping, read, write and sync write
with status packets and error bits; its present position moves toward the goal
at the set speed. Faults for tests: an unplugged servo (no answer: the master
times out), corrupted answers (bad checksum), garbage on the line, error bits.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty

from hardware.dynamixel import MODELS, ServoModel

BROADCAST = 0xFE
PING, READ, WRITE, SYNC_WRITE = 0x01, 0x02, 0x03, 0x83
STATUS_2 = 0x55
# Protocol 1.0 error bits, protocol 2.0 error numbers.
ERR1_CHECKSUM, ERR1_INSTRUCTION, ERR1_RANGE = 0x10, 0x40, 0x08
ERR2_INSTRUCTION, ERR2_CRC, ERR2_ACCESS = 0x02, 0x03, 0x07


def crc16(data: bytes) -> int:
    """Protocol 2.0's CRC-16 (polynomial 0x8005, initial value 0, most significant bit first)."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def checksum1(body: bytes) -> int:
    """Protocol 1.0's checksum over id, length, instruction/error and parameters."""
    return (~sum(body)) & 0xFF


class EmulatedServo:
    """One servo: its control table, and the motion of its horn toward the goal."""

    def __init__(self, servo_id: int, model: ServoModel, firmware: int = 40):
        self.id = servo_id
        self.model = model
        self.table = bytearray(256)
        self.error = 0  # hardware error bits / alert reported in every status
        self.plugged = True
        self._put(0, 2, model.number)
        self._put(model.firmware_addr, 1, firmware)
        self._put(model.goal_addr, model.position_size, model.center)
        self._from = float(model.center)
        self._since = time.monotonic()

    def _put(self, addr: int, size: int, value: int) -> None:
        self.table[addr : addr + size] = int(value).to_bytes(size, "little", signed=False)

    def _get(self, addr: int, size: int) -> int:
        return int.from_bytes(self.table[addr : addr + size], "little")

    @property
    def goal(self) -> int:
        return self._get(self.model.goal_addr, self.model.position_size)

    @property
    def torque(self) -> bool:
        return bool(self.table[self.model.torque_addr])

    def present(self) -> float:
        """Present position in ticks: moving toward the goal at the set speed while torque is on."""
        if not self.torque:
            return self._from
        m = self.model
        units = self._get(m.speed_addr, 2 if m.protocol == 1 else 4)
        rpm = m.max_speed_rpm if units == 0 else min(units * m.rpm_per_speed_unit, m.max_speed_rpm)
        ticks_per_s = rpm * 6.0 / m.deg_per_tick
        travel = ticks_per_s * (time.monotonic() - self._since)
        delta = self.goal - self._from
        return self.goal if abs(delta) <= travel else self._from + travel * (1 if delta > 0 else -1)

    def read(self, addr: int, size: int) -> bytes:
        m = self.model
        position = int(round(self.present()))
        self._put(m.present_addr, m.position_size, position)
        self.table[m.moving_addr] = int(position != self.goal)
        return bytes(self.table[addr : addr + size])

    def write(self, addr: int, data: bytes) -> None:
        m = self.model
        end = addr + len(data)
        touches = lambda a: addr <= a < end  # noqa: E731
        if touches(m.goal_addr) or touches(m.torque_addr) or touches(m.speed_addr):
            # Motion restarts from where the horn is now.
            self._from, self._since = self.present(), time.monotonic()
        self.table[addr:end] = data


class EmulatedBus:
    """Servos on a pseudo-terminal: open `port` with dynamixel-sdk; `close()` stops it."""

    def __init__(self, servos: dict[int, str], protocol: int = 1, reply_delay_s: float = 0.0):
        """`servos` maps id -> model name (see MODELS); all must speak `protocol`."""
        self.protocol = protocol
        self.reply_delay_s = reply_delay_s
        self.servos: dict[int, EmulatedServo] = {}
        for servo_id, name in servos.items():
            if name not in MODELS:
                raise ValueError(f"servo {servo_id}: model {name!r} unknown ({', '.join(MODELS)})")
            if MODELS[name].protocol != protocol:
                raise ValueError(f"servo {servo_id}: {name} does not speak protocol {protocol}")
            self.servos[servo_id] = EmulatedServo(servo_id, MODELS[name])
        self.corrupt_next = 0  # this many answers go out with a wrong checksum
        self.garbage = False  # answer every packet with noise instead
        self.packets = 0  # packets received, for tests
        self._master, slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self._stop = threading.Event()
        self._buffer = bytearray()
        self._thread = threading.Thread(target=self._serve, name="dynamixel-bus", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        os.close(self._master)
        os.close(self._slave)

    def __enter__(self) -> EmulatedBus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.01)
            if not ready:
                continue
            try:
                self._buffer.extend(os.read(self._master, 1024))
            except OSError:
                return
            while (packet := self._take()) is not None:
                self.packets += 1
                for reply in self._answer(*packet):
                    self._send(reply)

    def _send(self, reply: bytes) -> None:
        if self.reply_delay_s:
            time.sleep(self.reply_delay_s)
        if self.garbage:
            reply = bytes((b * 37 + 11) & 0xFF for b in reply)
        elif self.corrupt_next > 0:
            self.corrupt_next -= 1
            reply = reply[:-1] + bytes([(reply[-1] + 1) & 0xFF])
        os.write(self._master, reply)

    # -- framing ---------------------------------------------------------------

    def _take(self) -> tuple[int, int, bytes, bool] | None:
        """The next complete packet in the buffer as (id, instruction, params, intact)."""
        buf = self._buffer
        header = b"\xff\xff" if self.protocol == 1 else b"\xff\xff\xfd\x00"
        start = buf.find(header)
        if start < 0:
            del buf[: max(len(buf) - len(header) + 1, 0)]
            return None
        del buf[:start]
        if self.protocol == 1:
            if len(buf) < 4 or len(buf) < 4 + buf[3]:
                return None
            length = buf[3]
            body = bytes(buf[2 : 4 + length - 1])
            intact = checksum1(body) == buf[3 + length]
            del buf[: 4 + length]
            return body[0], body[2], body[3:], intact
        if len(buf) < 7:
            return None
        length = buf[5] | buf[6] << 8
        if len(buf) < 7 + length:
            return None
        raw = bytes(buf[: 7 + length])
        del buf[: 7 + length]
        intact = crc16(raw[:-2]) == (raw[-2] | raw[-1] << 8)
        payload = raw[8:-2].replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")  # byte unstuffing
        return raw[4], raw[7], payload, intact

    def _status(self, servo: EmulatedServo, error: int, params: bytes = b"") -> bytes:
        if self.protocol == 1:
            body = bytes([servo.id, len(params) + 2, error | servo.error]) + params
            return b"\xff\xff" + body + bytes([checksum1(body)])
        error2 = error | (0x80 if servo.error else 0)
        stuffed = (bytes([STATUS_2, error2]) + params).replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")
        length = len(stuffed) + 2
        packet = b"\xff\xff\xfd\x00" + bytes([servo.id, length & 0xFF, length >> 8]) + stuffed
        crc = crc16(packet)
        return packet + bytes([crc & 0xFF, crc >> 8])

    # -- instructions ----------------------------------------------------------

    def _answer(self, servo_id: int, inst: int, params: bytes, intact: bool) -> list[bytes]:
        if inst == SYNC_WRITE and servo_id == BROADCAST and intact:
            self._sync_write(params)
            return []
        servo = self.servos.get(servo_id)
        if servo is None or not servo.plugged:
            return []  # nobody there: the master times out
        if not intact:
            error = ERR1_CHECKSUM if self.protocol == 1 else ERR2_CRC
            return [self._status(servo, error)]
        p2 = self.protocol == 2
        if inst == PING:
            if p2:
                info = servo.read(0, 2) + servo.read(servo.model.firmware_addr, 1)
                return [self._status(servo, 0, info)]
            return [self._status(servo, 0)]
        if inst == READ:
            addr, size = (params[0] | params[1] << 8, params[2] | params[3] << 8) if p2 else params
            if addr + size > len(servo.table):
                return [self._status(servo, ERR2_ACCESS if p2 else ERR1_RANGE)]
            return [self._status(servo, 0, servo.read(addr, size))]
        if inst == WRITE:
            addr, data = (params[0] | params[1] << 8, params[2:]) if p2 else (params[0], params[1:])
            if addr + len(data) > len(servo.table):
                return [self._status(servo, ERR2_ACCESS if p2 else ERR1_RANGE)]
            servo.write(addr, data)
            return [self._status(servo, 0)]
        return [self._status(servo, ERR2_INSTRUCTION if p2 else ERR1_INSTRUCTION)]

    def _sync_write(self, params: bytes) -> None:
        if self.protocol == 1:
            addr, size, rest = params[0], params[1], params[2:]
        else:
            addr, size, rest = params[0] | params[1] << 8, params[2] | params[3] << 8, params[4:]
        for i in range(0, len(rest) - size, size + 1):
            servo = self.servos.get(rest[i])
            if servo is not None and servo.plugged:
                servo.write(addr, rest[i + 1 : i + 1 + size])
