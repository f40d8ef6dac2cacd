"""Chooses and builds the devices a configuration asks for: real ones or the simulated world."""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from pathlib import Path

from app.config import Config
from app.object_models import load_object_model
from app.paths import data_dir
from app.tabletop import load_depth_frame, make_table_scene
from facedb import FaceDB
from hardware.dynamixel import DynamixelHead, JointConfig
from hardware.fixed_head import FixedHead
from hardware.frame_feed import FrameFeed
from hardware.opencv_camera import OpenCVCamera
from hardware.pcd_camera import PcdCamera
from hardware.protocols import JointLimits
from hardware.sim import (
    SimulatedCamera,
    SimulatedHead,
    World,
    demo_scenario,
    poster_scenario,
    turn_scenario,
    walk_scenario,
)
from hardware.sim.depth import SimulatedDepthCamera
from hardware.speaker import make_speaker
from perception.face_detector import FaceDetector
from speech.commands import CommandLanguage, command_language
from states.background_model import BackgroundModel
from states.follow_face import FollowSettings
from states.learn_person import LearnSettings
from states.people import FaceSettings, People
from states.robot import Robot

log = logging.getLogger(__name__)

SCENARIOS = {
    "walk": walk_scenario,
    "poster": poster_scenario,
    "turn": turn_scenario,
    "demo": demo_scenario,
}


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


def add_objects(robot: Robot, config: Config, data: Path, simulated: bool) -> None:
    """The depth camera and object model for "what is this", when one is configured."""
    kind = config.objects.depth
    if kind == "auto":
        kind = "sim" if simulated else "none"
    if kind == "none":
        return
    if kind == "sim":
        head = robot.head
        robot.depth = SimulatedDepthCamera(
            make_table_scene(), pose=head.position, now=robot.clock.now, seed=config.sim.seed
        )
    else:
        robot.depth = PcdCamera(kind, load_depth_frame)
    robot.objects = BackgroundModel(
        lambda progress: load_object_model(config.objects.model, data, progress)
    )


def build(
    config: Config, simulated: bool, data: Path | None = None, faces: Path | None = None
) -> Build:
    """The robot for `config`; `simulated` puts camera and head in the simulated world;
    `data` is the data directory (default: app.paths.data_dir()), `faces` the face
    database's folder when it is not the data directory."""
    built = _build_devices(config, simulated)
    data = data or data_dir()
    add_objects(built.robot, config, data, built.world is not None)
    if built.world is not None and isinstance(built.robot.depth, SimulatedDepthCamera):
        built.world.table = built.robot.depth.scene  # the colour camera sees the same table
        built.robot.depth.world = built.world  # and the depth camera the room and the people
    if config.follow.depth and built.robot.depth is None:
        log.warning(
            "follow.depth is on, but objects.depth = %r gives no depth camera: "
            "following on colour alone",
            config.objects.depth,
        )
    built.robot.people = People(FaceDB(faces or data), face_settings(config))
    built.robot.language = config.speech.language
    return built


def session_language(config: Config) -> CommandLanguage:
    """The commands a session understands: the configured language, answers included."""
    return command_language(config.speech.language, answers=True)


def face_settings(config: Config) -> FaceSettings:
    f = config.faces
    learn = LearnSettings(
        images=f.images_per_person, min_sharpness=f.min_sharpness, min_face_px=f.min_face_px
    )
    return FaceSettings(method=f.method, learn=learn, vote_decay=f.vote_decay)


def _build_devices(config: Config, simulated: bool) -> Build:
    voice = {"voice": config.speaker.voice or config.speech.language, "rate": config.speaker.rate}
    speaker = make_speaker(
        config.speaker.kind, **(voice if config.speaker.kind != "transcript" else {})
    )
    detector = build_detector(config)
    fov = (config.camera.fov_deg[0], config.camera.fov_deg[1])
    if simulated or config.head.kind == "sim":
        world = SCENARIOS[config.sim.scenario](seed=config.sim.seed)
        world.head = head = SimulatedHead(
            limits=limits_of(config),
            max_speed_dps=config.head.max_speed_dps,
            max_accel_dps2=config.head.max_accel_dps2,
            start=world.start_pose,
        )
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
        config.camera.source,
        width=config.camera.width,
        height=config.camera.height,
        fov_deg=fov,
        max_pixels=config.limits.max_image_pixels,
    )
    follow = build_follow_settings(config, live=True)
    robot = Robot(camera, build_head(config), speaker, FrameFeed(lockstep=False), detector, follow)
    return Build(robot, None)
