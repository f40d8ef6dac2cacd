"""The follow loop in a simulated world, frame by frame, with the world's truth beside each
frame (for tests that check what the head followed)."""

from app.recording import truth_dict
from app.report import aims_at
from geometry import Pinhole
from hardware.frame_feed import FrameFeed
from hardware.protocols import HeadPose
from hardware.sim import SimulatedCamera, SimulatedHead, World
from hardware.sim.depth import SimulatedDepthCamera
from perception.face_detector import FaceDetector
from states.follow_face import FollowFace, FollowSettings

FPS = 30.0


def follow_in(
    world: World,
    seconds: float,
    depth: bool,
    start: HeadPose | None = None,
    max_range_m: float | None = None,
    on_lost=None,
):
    """Each frame's (FollowStep, {name: FaceTruth}) over `seconds` of following in `world`,
    with the depth camera's people on or off, the head starting at `start`."""
    if start is not None:
        world.head = SimulatedHead(start=start)
    camera = SimulatedCamera(world)
    camera.open()
    head = world.head
    head.open()
    head.set_torque(True)
    ranged = {} if max_range_m is None else {"max_range_m": max_range_m}
    sensor = SimulatedDepthCamera(
        None, head.position, now=lambda: world.t, world=world, seed=world.seed, **ranged
    )
    sensor.open()
    follow = FollowFace(
        head,
        Pinhole.from_fov(camera.width, camera.height, camera.fov_deg),
        FaceDetector(),
        FrameFeed().subscribe(),
        FollowSettings(depth=depth),
        depth=sensor,
        on_lost=on_lost,
    )
    frames = []
    for _ in range(int(seconds * FPS)):
        world.step(1.0 / FPS)
        truths = {t.name: t for t in camera.truth()}
        frames.append((follow.step(camera.read()), truths))
    return frames


def aim(step):
    """Where the head aims on this frame: the followed face, else the followed body's head."""
    if step.track is not None:
        return step.track.box.center
    return step.body.center if step.body is not None else None


def on(point, truths, name: str, grow: float = 1.0) -> bool:
    """The point lies on this face's box (grown about its centre), nearer it than any other
    (the session report's rule, app/report.aims_at)."""
    data = [truth_dict(t) for t in truths.values()]
    return aims_at(point, truth_dict(truths[name]), data, grow)
