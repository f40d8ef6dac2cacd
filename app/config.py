"""Eva's configuration: one TOML file, every key defaulted, wrong keys and values named.

Each [section] is a dataclass below; its fields are the keys; CHOICES and RANGES say
which values each may take. `load_config` reads a file over the defaults, `set_value`
sets one key, both checking it; `dump_toml` prints the effective configuration.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints


class ConfigError(ValueError):
    """A configuration file or value that Eva cannot use; the message names it."""


@dataclass
class CameraConfig:
    source: str = "0"  # device index, video file or folder of images
    width: int = 640
    height: int = 480
    fov_deg: list[float] = field(default_factory=lambda: [58.0, 45.0])


@dataclass
class HeadConfig:
    kind: str = "fixed"  # "fixed" (camera without servos), "dynamixel" or "sim"
    pan_min: float = -90.0
    pan_max: float = 90.0
    tilt_min: float = -30.0
    tilt_max: float = 30.0
    max_speed_dps: float = 300.0  # the simulated servos
    max_accel_dps2: float = 1500.0
    # Dynamixel bus; head angle a is servo angle direction * a + zero_offset_deg.
    port: str = "/dev/ttyUSB0"
    baud: int = 1000000
    protocol: float = 1.0  # 1.0: AX-12A/AX-18A, 2.0: XL430/XM430
    speed_dps: float = 120.0
    retries: int = 3
    pan_id: int = 1
    pan_model: str = "AX-12A"
    pan_direction: int = 1
    pan_zero_offset_deg: float = 0.0
    tilt_id: int = 2
    tilt_model: str = "AX-12A"
    tilt_direction: int = 1
    tilt_zero_offset_deg: float = 0.0


@dataclass
class SpeakerConfig:
    kind: str = "auto"  # "auto" (espeak-ng if installed), "espeak" or "transcript"
    voice: str = ""  # an espeak-ng voice; empty: the one of speech.language
    rate: int = 160


@dataclass
class DetectorConfig:
    cascade: str = "default"  # "default", "alt2" or the path of a cascade XML
    scale_factor: float = 1.1
    min_neighbors: int = 5
    min_size: int = 24
    full_frame_scale: float = 0.5


@dataclass
class FollowConfig:
    tracker: str = "kalman"  # "kalman", "lk" or "particle"
    confirm_hits: int = 3  # detections before a new face may become the followed one
    full_scan_every: int = 15
    scan_after_s: float = 1.0
    scan_hold_s: float = 3.0
    q_position: float = 4.0  # Kalman process noise, px^2 (thesis: 0.01)
    q_velocity: float = 2500.0  # (px/s)^2 (thesis: 0.01)
    r: float = 42.25  # detection noise, px^2 (thesis: 6.5 px squared)
    depth: bool = False  # true: follow only a face on a person's body (needs a depth camera)


@dataclass
class SimConfig:
    seed: int = 0
    scenario: str = "walk"  # walk, poster, turn or demo (hardware/sim/scenarios.py)
    fps: float = 30.0


@dataclass
class FacesConfig:
    method: str = "lbph"  # "eigen", "fisher" or "lbph"
    images_per_person: int = 50  # face crops collected when learning a person
    min_sharpness: float = 30.0  # variance of the Laplacian below this is too blurred
    min_face_px: int = 48  # smaller faces carry too little detail
    vote_decay: float = 0.8  # how fast a tracked face forgets the names it was given


@dataclass
class ObjectsConfig:
    # "auto" (the simulated table in the simulated world, none on real devices), "none",
    # "sim", or a .pcd/.ply file or a folder of them
    depth: str = "auto"
    model: str = ""  # a model from `eva objects train`; empty: the built-in objects' model
    frames: int = 3  # depth frames averaged per look


@dataclass
class SpeechConfig:
    language: str = "en"  # of the commands and of Eva's answers: "en" or "de"
    wake_word: bool = False  # true: only commands that begin with "Eva" count
    # "auto": vosk when a vosk model is there, else Whisper, else pocketsphinx; or one by name
    engine: str = "auto"
    vosk_model: str = ""  # a vosk model folder; empty: $VOSK_MODEL_PATH
    whisper_model: str = ""  # a CTranslate2 Whisper folder; empty: the bundled tiny.en
    confidence_threshold: float = 0.5  # below it Eva asks again instead of acting
    # pocketsphinx's acoustic model as shipped ("none", for people) or adapted to espeak-ng
    adaptation: str = "none"
    device: str = ""  # microphone by name or index; empty: the default input


@dataclass
class DashboardConfig:
    host: str = "127.0.0.1"  # any other address needs the token on every request
    port: int = 8080
    token: str = ""  # empty: generated and printed at start when one is needed


@dataclass
class RosConfig:
    enabled: bool = False  # true: every session is a ROS 2 peer (as `eva run --ros`)
    domain_id: int = -1  # the DDS domain; -1: $ROS_DOMAIN_ID, else 0
    namespace: str = "/eva"  # of every topic but /diagnostics: one per Eva on a domain
    camera: str = "annotated"  # the camera topic: "annotated", "raw" or "off"
    camera_hz: float = 5.0  # at most this many images a second


@dataclass
class LimitsConfig:
    # the largest image Eva decodes (photos for `people add`, an image-folder camera), read
    # from the file's header first: a small file can claim a picture of gigabytes
    max_image_pixels: int = 40_000_000


@dataclass
class Config:
    camera: CameraConfig = field(default_factory=CameraConfig)
    head: HeadConfig = field(default_factory=HeadConfig)
    speaker: SpeakerConfig = field(default_factory=SpeakerConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    follow: FollowConfig = field(default_factory=FollowConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    faces: FacesConfig = field(default_factory=FacesConfig)
    objects: ObjectsConfig = field(default_factory=ObjectsConfig)
    speech: SpeechConfig = field(default_factory=SpeechConfig)
    dashboard: DashboardConfig = field(default_factory=DashboardConfig)
    ros: RosConfig = field(default_factory=RosConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)


CHOICES = {
    ("head", "kind"): ("fixed", "dynamixel", "sim"),
    ("head", "protocol"): (1.0, 2.0),
    ("head", "pan_direction"): (1, -1),
    ("head", "tilt_direction"): (1, -1),
    ("follow", "tracker"): ("kalman", "lk", "particle"),
    ("faces", "method"): ("eigen", "fisher", "lbph"),
    ("speech", "engine"): ("auto", "whisper", "vosk", "pocketsphinx"),
    ("speech", "language"): ("en", "de"),
    ("speech", "adaptation"): ("none", "espeak"),
    ("speaker", "kind"): ("auto", "espeak", "transcript"),
    ("sim", "scenario"): ("walk", "poster", "turn", "demo"),
    ("ros", "camera"): ("annotated", "raw", "off"),
}


@dataclass(frozen=True)
class Range:
    """The values a numeric key may take: low..high, each end in or out; NaN never is."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False
    why: str = ""

    def __contains__(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def __str__(self) -> str:
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"{left}{_number(self.low)}, {_number(self.high)}{right}"


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


_SERVO_DEG = Range(-180.0, 180.0, why="a servo turns at most 180 degrees either way")
_POSITIVE = Range(0.0, 1e9, low_open=True)
_SECONDS = Range(0.0, 3600.0)
_PIXELS = Range(16, 8192, why="pixels")
_SPEED_DPS = Range(0.0, 3600.0, low_open=True, why="degrees per second")

# Every numeric key not in CHOICES, with the values Eva can work with (for a list, each
# element); tests/test_config.py fails on a numeric key that is in neither.
RANGES: dict[tuple[str, str], Range] = {
    ("camera", "width"): _PIXELS,
    ("camera", "height"): _PIXELS,
    ("camera", "fov_deg"): Range(0.0, 180.0, True, True, why="degrees"),
    ("head", "pan_min"): _SERVO_DEG,
    ("head", "pan_max"): _SERVO_DEG,
    ("head", "tilt_min"): _SERVO_DEG,
    ("head", "tilt_max"): _SERVO_DEG,
    ("head", "max_speed_dps"): _SPEED_DPS,
    ("head", "max_accel_dps2"): Range(0.0, 100_000.0, low_open=True, why="degrees per s^2"),
    ("head", "baud"): Range(7843, 4_500_000, why="an AX-12A's slowest, an X430's fastest"),
    ("head", "speed_dps"): _SPEED_DPS,
    ("head", "retries"): Range(0, 20),
    ("head", "pan_id"): Range(0, 252, why="Dynamixel ids"),
    ("head", "pan_zero_offset_deg"): _SERVO_DEG,
    ("head", "tilt_id"): Range(0, 252, why="Dynamixel ids"),
    ("head", "tilt_zero_offset_deg"): _SERVO_DEG,
    ("speaker", "rate"): Range(80, 450, why="espeak-ng's words per minute"),
    ("detector", "scale_factor"): Range(1.0, 2.0, True, True),
    ("detector", "min_neighbors"): Range(0, 100),
    ("detector", "min_size"): Range(1, 8192, why="pixels"),
    ("detector", "full_frame_scale"): Range(0.1, 1.0),
    ("follow", "confirm_hits"): Range(1, 1000),
    ("follow", "full_scan_every"): Range(1, 10_000, why="frames"),
    ("follow", "scan_after_s"): _SECONDS,
    ("follow", "scan_hold_s"): _SECONDS,
    ("follow", "q_position"): _POSITIVE,
    ("follow", "q_velocity"): _POSITIVE,
    ("follow", "r"): _POSITIVE,
    ("sim", "seed"): Range(0, 2**32 - 1),
    ("sim", "fps"): Range(0.0, 240.0, low_open=True, why="frames per second"),
    ("faces", "images_per_person"): Range(1, 1000),
    ("faces", "min_sharpness"): Range(0.0, 1e6),
    ("faces", "min_face_px"): Range(1, 8192, why="pixels"),
    ("faces", "vote_decay"): Range(0.0, 1.0),
    ("objects", "frames"): Range(1, 100),
    ("speech", "confidence_threshold"): Range(0.0, 1.0),
    ("dashboard", "port"): Range(1, 65535),
    ("limits", "max_image_pixels"): Range(1_000_000, 1_000_000_000),
    ("ros", "domain_id"): Range(-1, 232, why="ROS 2's domain ids; -1: $ROS_DOMAIN_ID"),
    ("ros", "camera_hz"): Range(0.0, 30.0, low_open=True, why="images per second"),
}
# (section, lower key, upper key): the lower must lie below the upper.
ORDERED = (("head", "pan_min", "pan_max"), ("head", "tilt_min", "tilt_max"))


def load_config(path: str | Path | None = None) -> Config:
    """The defaults, overridden by the TOML file at `path` if given."""
    config = Config()
    if path is None:
        return config
    path = Path(path)
    try:
        # utf-8-sig: the byte-order mark some editors write is no TOML (a command file takes it)
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise ConfigError(f"config file {path}: does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"config file {path}: cannot be read ({err})") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"config file {path}: not valid TOML ({err})") from None
    return apply(config, data, str(path))


def apply(config: Config, data: dict[str, Any], origin: str = "config") -> Config:
    """Set the keys of `data` ({section: {key: value}}) on `config`, checking each; when one
    is wrong, `config` is left as it was and the ConfigError names it."""
    candidate = copy.deepcopy(config)
    sections = {f.name: f for f in dataclasses.fields(config)}
    for section, values in data.items():
        if section not in sections:
            raise ConfigError(
                f"{origin}: unknown section [{section}] (known: {', '.join(sections)})"
            )
        if not isinstance(values, dict):
            raise ConfigError(f"{origin}: [{section}] must be a table of keys")
        target = getattr(candidate, section)
        hints = get_type_hints(type(target))
        for key, value in values.items():
            if key not in hints:
                known = ", ".join(hints)
                raise ConfigError(f"{origin}: unknown key {section}.{key} (known: {known})")
            setattr(target, key, _checked(f"{section}.{key}", hints[key], value, origin))
            choices = CHOICES.get((section, key))
            if choices and value not in choices:
                named = ", ".join(map(str, choices))
                raise ConfigError(f"{origin}: {section}.{key} = {value!r} is not one of {named}")
    _check_ranges(candidate, origin)
    for section in sections:
        vars(getattr(config, section)).update(vars(getattr(candidate, section)))
    return config


MIN_TOKEN_CHARS = 16
_TOKEN_CHAR = re.compile(r"[A-Za-z0-9._~-]")  # what a URL and a cookie carry unchanged


def token_problem(token: str) -> str | None:
    """What is wrong with a dashboard token (too short to guess, or a character that would
    not travel unchanged in a URL and a cookie), or None."""
    if len(token) < MIN_TOKEN_CHARS:
        return f"must be at least {MIN_TOKEN_CHARS} characters; it has {len(token)}"
    bad = next((c for c in token if not _TOKEN_CHAR.fullmatch(c)), None)
    if bad is None:
        return None
    held = "a space" if bad == " " else ("whitespace " if bad.isspace() else "") + repr(bad)
    return (
        "may hold only letters, digits and - _ . ~ (it goes into a URL and a cookie as it"
        f" is); it holds {held}. Leave it empty to have one generated"
    )


def _check_ranges(config: Config, origin: str) -> None:
    """Values of the right type that no device could work with, each named with its range."""
    problems, wrong = [], set()
    for (section, key), allowed in RANGES.items():
        value = getattr(getattr(config, section), key)
        if not all(v in allowed for v in (value if isinstance(value, list) else [value])):
            why = f" ({allowed.why})" if allowed.why else ""
            each = "each " if isinstance(value, list) else ""
            problems.append(f"{section}.{key} = {value!r}: {each}must lie in {allowed}{why}")
            wrong.add((section, key))
    if len(config.camera.fov_deg) != 2:
        problems.append("camera.fov_deg must be [horizontal, vertical]")
    token = config.dashboard.token
    if token and (problem := token_problem(token)) is not None:  # empty: one is generated
        problems.append(f"dashboard.token {problem}")
    for section, low, high in ORDERED:
        values = getattr(config, section)
        if {(section, low), (section, high)} & wrong:
            continue  # already named
        if not getattr(values, low) < getattr(values, high):
            problems.append(
                f"{section}.{low} = {getattr(values, low)!r} must lie below"
                f" {section}.{high} = {getattr(values, high)!r}"
            )
    if problems:
        raise ConfigError(f"{origin}: " + "; ".join(problems))


def set_value(config: Config, dotted: str, value: Any) -> Config:
    """Override one key, e.g. from a CLI flag: set_value(cfg, "sim.seed", 3)."""
    section, _, key = dotted.partition(".")
    return apply(config, {section: {key: value}}, "option")


def _checked(name: str, hint: Any, value: Any, origin: str) -> Any:
    def wrong(expected: str) -> ConfigError:
        return ConfigError(f"{origin}: {name} must be {expected}, got {value!r}")

    if hint is bool:
        if not isinstance(value, bool):
            raise wrong("true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong("a whole number")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise wrong("a number")
        return float(value)
    if hint is str:
        if isinstance(value, int) and not isinstance(value, bool):
            return str(value)  # camera.source = 0 is meant as "0"
        if not isinstance(value, str):
            raise wrong("a string")
        return value
    if hint == list[float]:
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise wrong("a list of numbers")
        return [float(v) for v in value]
    raise TypeError(f"config field {name} has unsupported type {hint}")


def dump_toml(config: Config) -> str:
    """The configuration as TOML that `load_config` reads back to the same values."""
    lines: list[str] = []
    for section in dataclasses.fields(config):
        lines.append(f"[{section.name}]")
        for key, value in dataclasses.asdict(getattr(config, section.name)).items():
            lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{escaped}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)
