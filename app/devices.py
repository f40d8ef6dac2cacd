"""Chooses and builds the devices a configuration asks for: real ones or the simulated world."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from app.config import Config
from hardware.dynamixel import DynamixelHead, JointConfig
from hardware.fixed_head import FixedHead
from hardware.frame_feed import FrameFeed
from hardware.opencv_camera import OpenCVCamera
from hardware.protocols import JointLimits
from hardware.sim import SimulatedCamera, SimulatedHead, World, poster_scenario, walk_scenario
from hardware.speaker import make_speaker
from perception.face_detector import FaceDetector
from states.follow_face import FollowSettings
from states.robot import Robot

SCENARIOS = {"walk": walk_scenario, "poster": poster_scenario}


class SimClock:
    """Session time of the simulated world; sleeping steps the world instead of waiting."""

    def __init__(self, world: World, dt: float):
        self.world = world
        self.dt = dt

    def now(self) -> float:
        return self.world.t

    def sleep(self, seconds: float) -> None:
        for _ in range(max(int(round(seconds / self.dt)), 1)):
            self.world.step(self.dt)


@dataclass
class Build:
    """A robot ready for a session, and the world it lives in when simulated."""

    robot: Robot
    world: World | None


def limits_of(config: Config) -> JointLimits:
    h = config.head
    return JointLimits(h.pan_min, h.pan_max, h.tilt_min, h.tilt_max)


def build_detector(config: Config) -> FaceDetector:
    d = config.detector
    return FaceDetector(
        cascade=d.cascade,
        scale_factor=d.scale_factor,
        min_neighbors=d.min_neighbors,
        min_size=d.min_size,
        full_frame_scale=d.full_frame_scale,
    )


def build_follow_settings(config: Config, live: bool = False) -> FollowSettings:
    """`live`: scan the whole frame in a worker thread so no camera frame waits for it
    (never in the lockstep simulation, whose seed must give the same session)."""
    return FollowSettings(**dataclasses.asdict(config.follow), background_scan=live)


def build_head(config: Config):
    """The real head the configuration names: servos on a Dynamixel bus, or none."""
    h = config.head
    if h.kind != "dynamixel":
        return FixedHead(limits_of(config))
    return DynamixelHead(
        h.port,
        pan=JointConfig(
            h.pan_id, h.pan_model, h.pan_min, h.pan_max, h.pan_direction, h.pan_zero_offset_deg
        ),
        tilt=JointConfig(
            h.tilt_id,
            h.tilt_model,
            h.tilt_min,
            h.tilt_max,
            h.tilt_direction,
            h.tilt_zero_offset_deg,
        ),
        baud=h.baud,
        protocol=h.protocol,
        speed_dps=h.speed_dps,
        retries=h.retries,
    )


def build(config: Config, simulated: bool) -> Build:
    """The robot for `config`; `simulated` puts camera and head in the simulated world."""
    voice = {"voice": config.speaker.voice, "rate": config.speaker.rate}
    speaker = make_speaker(
        config.speaker.kind, **(voice if config.speaker.kind != "transcript" else {})
    )
    detector = build_detector(config)
    fov = (config.camera.fov_deg[0], config.camera.fov_deg[1])
    if simulated or config.head.kind == "sim":
        head = SimulatedHead(
            limits=limits_of(config),
            max_speed_dps=config.head.max_speed_dps,
            max_accel_dps2=config.head.max_accel_dps2,
        )
        world = SCENARIOS[config.sim.scenario](seed=config.sim.seed)
        world.head = head
        camera = SimulatedCamera(
            world,
            width=config.camera.width,
            height=config.camera.height,
            fov_deg=fov,
            seed=config.sim.seed,
        )
        clock = SimClock(world, 1.0 / config.sim.fps)
        follow = build_follow_settings(config)
        robot = Robot(camera, head, speaker, FrameFeed(lockstep=True), detector, follow, clock)
        return Build(robot, world)
    camera = OpenCVCamera(
        config.camera.source, width=config.camera.width, height=config.camera.height, fov_deg=fov
    )
    follow = build_follow_settings(config, live=True)
    robot = Robot(camera, build_head(config), speaker, FrameFeed(lockstep=False), detector, follow)
    return Build(robot, None)
