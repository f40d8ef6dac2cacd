"""The pan/tilt head on two Dynamixel servos, through dynamixel-sdk (protocol 1.0 and 2.0).

AX-12A/AX-18A speak protocol 1.0, XL430/XM430 protocol 2.0 (control-table
addresses in REFERENCE.md, "Hardware facts"). Each joint has its own id,
model, angle limits, direction and zero offset. Goals go out to both joints
in one sync write, so a new goal replaces the previous one at once. A failed
exchange is retried, then reported as DeviceError naming the servo.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

from hardware.protocols import DeviceError, HeadPose, JointLimits

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ServoModel:
    """The control-table addresses a servo model answers, and its units."""

    name: str
    protocol: int
    number: int  # model number at address 0
    firmware_addr: int
    torque_addr: int
    goal_addr: int
    speed_addr: int  # moving speed (1.0) or profile velocity (2.0)
    present_addr: int
    moving_addr: int
    position_size: int
    deg_per_tick: float
    center: int
    rpm_per_speed_unit: float
    max_speed_rpm: float

    @property
    def speed_size(self) -> int:
        return 2 if self.protocol == 1 else 4

    @property
    def ticks(self) -> int:
        return 1024 if self.protocol == 1 else 4096


_AX = dict(
    protocol=1,
    firmware_addr=2,
    torque_addr=24,
    goal_addr=30,
    speed_addr=32,
    present_addr=36,
    moving_addr=46,
    position_size=2,
    deg_per_tick=300.0 / 1024.0,
    center=512,
    rpm_per_speed_unit=0.111,
    max_speed_rpm=114.0,
)
_X = dict(
    protocol=2,
    firmware_addr=6,
    torque_addr=64,
    goal_addr=116,
    speed_addr=112,
    present_addr=132,
    moving_addr=122,
    position_size=4,
    deg_per_tick=360.0 / 4096.0,
    center=2048,
    rpm_per_speed_unit=0.229,
    max_speed_rpm=57.0,
)
MODELS = {
    "AX-12A": ServoModel("AX-12A", number=12, **_AX),
    "AX-18A": ServoModel("AX-18A", number=18, **_AX),
    "XL430-W250": ServoModel("XL430-W250", number=1060, **_X),
    "XM430-W350": ServoModel("XM430-W350", number=1020, **_X),
}


@dataclass(frozen=True)
class JointConfig:
    """One servo of the head: head angle a maps to servo angle direction * a + zero_offset_deg."""

    id: int
    model: str = "AX-12A"
    min_deg: float = -90.0
    max_deg: float = 90.0
    direction: int = 1
    zero_offset_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"servo {self.id}: model {self.model!r} unknown ({', '.join(MODELS)})")
        if not 0 <= self.id <= 252:
            raise ValueError(f"servo id {self.id}: must be 0..252")
        if self.direction not in (1, -1):
            raise ValueError(f"servo {self.id}: direction must be 1 or -1, got {self.direction}")
        if self.min_deg >= self.max_deg:
            raise ValueError(f"servo {self.id}: min_deg {self.min_deg} >= max_deg {self.max_deg}")


@dataclass(frozen=True)
class ServoInfo:
    """What `check` found on the bus for one joint."""

    joint: str
    id: int
    model_number: int
    model: str
    firmware: int
    position_deg: float


class DynamixelHead:
    """Implements PanTiltHead on a Dynamixel bus."""

    def __init__(
        self,
        port: str,
        pan: JointConfig,
        tilt: JointConfig,
        baud: int = 1_000_000,
        protocol: float = 1.0,
        speed_dps: float = 120.0,
        retries: int = 3,
    ):
        for joint in (pan, tilt):
            if MODELS[joint.model].protocol != int(protocol):
                raise ValueError(
                    f"servo {joint.id}: {joint.model} does not speak protocol {protocol}"
                )
        if pan.id == tilt.id:
            raise ValueError(f"pan and tilt servos share id {pan.id}")
        if speed_dps <= 0:
            raise ValueError(f"head speed_dps must be > 0, got {speed_dps}")
        self.port = port
        self.pan = pan
        self.tilt = tilt
        self.baud = baud
        self.protocol = protocol
        self.speed_dps = speed_dps
        self.retries = retries
        self.name = f"dynamixel head on {port}"
        self.limits = JointLimits(pan.min_deg, pan.max_deg, tilt.min_deg, tilt.max_deg)
        self._port = None
        self._packets = None
        self._lock = threading.Lock()  # the bus is half duplex: one exchange at a time

    # -- PanTiltHead -----------------------------------------------------------

    def open(self) -> None:
        """Open the port, ping both servos and check their models; set the speed."""
        import dynamixel_sdk as sdk

        port = sdk.PortHandler(self.port)
        try:
            opened = port.openPort()
        except Exception as err:  # pyserial raises its own SerialException (an OSError)
            raise DeviceError(
                self.name,
                f"cannot open {self.port}: {err}",
                "check the port name and that you may use it (dialout group)",
            ) from err
        if not opened:
            raise DeviceError(self.name, f"cannot open {self.port}")
        if not port.setBaudRate(self.baud):
            port.closePort()
            raise DeviceError(self.name, f"baud rate {self.baud} refused by {self.port}")
        self._port, self._packets = port, sdk.PacketHandler(self.protocol)
        try:
            for joint in (self.pan, self.tilt):
                number = self._ping(joint)
                if number != MODELS[joint.model].number:
                    raise DeviceError(
                        self.name,
                        f"servo {joint.id} is model number {number}, configured as {joint.model}",
                        "set the joint's model in the config",
                    )
                self._write(
                    joint,
                    MODELS[joint.model].speed_addr,
                    self._speed_units(joint),
                    MODELS[joint.model].speed_size,
                )
        except DeviceError:
            self.close()
            raise

    def move_to(self, goal: HeadPose) -> None:
        """Send both goals in one sync write; it replaces any goal not yet reached."""
        import dynamixel_sdk as sdk

        goal = self.limits.clamp(goal)
        model = MODELS[self.pan.model]
        group = sdk.GroupSyncWrite(
            self._require(), self._packets, model.goal_addr, model.position_size
        )
        for joint, angle in ((self.pan, goal.pan), (self.tilt, goal.tilt)):
            ticks = self._ticks(joint, angle)
            group.addParam(joint.id, ticks.to_bytes(model.position_size, "little"))
        self._retry("sending goals", lambda: (group.txPacket(), 0))  # no status to a broadcast

    def position(self) -> HeadPose:
        """Present positions read back from both servos."""
        angles = []
        for joint in (self.pan, self.tilt):
            model = MODELS[joint.model]
            ticks = self._read(joint, model.present_addr, model.position_size)
            angles.append(self._angle(joint, ticks))
        return HeadPose(*angles)

    def set_torque(self, on: bool) -> None:
        for joint in (self.pan, self.tilt):
            self._write(joint, MODELS[joint.model].torque_addr, int(on), 1)

    def close(self) -> None:
        if self._port is not None:
            self._port.closePort()
        self._port = None

    # -- bring-up ----------------------------------------------------------------

    def check(self) -> list[ServoInfo]:
        """Ping both servos and read model, firmware and position (for `eva head check`)."""
        found = []
        for name, joint in (("pan", self.pan), ("tilt", self.tilt)):
            model = MODELS[joint.model]
            number = self._ping(joint)
            firmware = self._read(joint, model.firmware_addr, 1)
            ticks = self._read(joint, model.present_addr, model.position_size)
            known = next((m.name for m in MODELS.values() if m.number == number), "unknown")
            found.append(
                ServoInfo(name, joint.id, number, known, firmware, self._angle(joint, ticks))
            )
        return found

    # -- units -----------------------------------------------------------------

    def _ticks(self, joint: JointConfig, angle: float) -> int:
        model = MODELS[joint.model]
        servo_deg = joint.direction * angle + joint.zero_offset_deg
        ticks = round(model.center + servo_deg / model.deg_per_tick)
        return min(max(ticks, 0), model.ticks - 1)

    def _angle(self, joint: JointConfig, ticks: int) -> float:
        model = MODELS[joint.model]
        servo_deg = (ticks - model.center) * model.deg_per_tick
        return (servo_deg - joint.zero_offset_deg) * joint.direction

    def _speed_units(self, joint: JointConfig) -> int:
        """speed_dps in the model's units; never 0, which on an AX means full speed."""
        model = MODELS[joint.model]
        units = round(self.speed_dps / 6.0 / model.rpm_per_speed_unit)
        return max(1, min(units, round(model.max_speed_rpm / model.rpm_per_speed_unit)))

    # -- bus access with retries -----------------------------------------------

    def _require(self):
        if self._port is None:
            raise DeviceError(self.name, "used before open()", "call open() first")
        return self._port

    def _ping(self, joint: JointConfig) -> int:
        return self._retry(
            f"pinging servo {joint.id}", lambda: self._packets.ping(self._require(), joint.id)
        )

    def _read(self, joint: JointConfig, addr: int, size: int) -> int:
        ph, port = self._packets, self._require()
        reader = {1: ph.read1ByteTxRx, 2: ph.read2ByteTxRx, 4: ph.read4ByteTxRx}[size]
        return self._retry(
            f"reading servo {joint.id} at {addr}", lambda: reader(port, joint.id, addr)
        )

    def _write(self, joint: JointConfig, addr: int, value: int, size: int) -> None:
        ph, port = self._packets, self._require()
        writer = {1: ph.write1ByteTxRx, 2: ph.write2ByteTxRx, 4: ph.write4ByteTxRx}[size]
        self._retry(
            f"writing servo {joint.id} at {addr}",
            lambda: writer(port, joint.id, addr, value),
        )

    def _retry(self, what: str, exchange):
        """Run one exchange up to 1 + retries times; DeviceError naming what failed.

        `exchange` returns (value, comm_result, error) as dynamixel-sdk does, or
        (comm_result, error) for a transmission without status.
        """
        cause = ""
        for attempt in range(1 + self.retries):
            with self._lock:
                result = exchange()
            value, comm, error = (None, *result) if len(result) == 2 else result
            if comm == 0 and not error:
                return value
            if comm != 0:
                cause = self._packets.getTxRxResult(comm)
            else:
                cause = self._packets.getRxPacketError(error)
            log.debug("%s: %s (attempt %d)", what, cause, attempt + 1)
            if comm == 0 and error:
                break  # the servo answered with an error: asking again will not help
        raise DeviceError(self.name, f"{what}: {cause}", "check the cable, power and servo ids")
