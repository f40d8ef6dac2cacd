"""Configuration: defaults, TOML overrides, and errors that name the bad key or value."""

import copy
import math
from typing import get_type_hints

import pytest

from app.config import (
    CHOICES,
    RANGES,
    Config,
    ConfigError,
    dump_toml,
    load_config,
    set_value,
)


def test_defaults_need_no_file():
    config = load_config(None)
    assert config.camera.width == 640 and config.head.pan_max == 90.0


def test_file_overrides_and_show_round_trips(tmp_path):
    path = tmp_path / "eva.toml"
    path.write_text("[camera]\nsource = 2\nfov_deg = [60, 40]\n[sim]\nseed = 7\n")
    config = load_config(path)
    assert config.camera.source == "2"
    assert config.camera.fov_deg == [60.0, 40.0]
    assert config.sim.seed == 7
    again = tmp_path / "again.toml"
    again.write_text(dump_toml(config))
    assert load_config(again) == config


@pytest.mark.parametrize(
    "text, named",
    [
        ("[camera]\nwidht = 3\n", "camera.widht"),
        ("[kamera]\nwidth = 3\n", "[kamera]"),
        ("[camera]\nwidth = 'wide'\n", "camera.width"),
        ("[head]\nkind = 'rocket'\n", "head.kind"),
        ("[camera]\nfov_deg = [58]\n", "camera.fov_deg"),
        ("[head]\npan_min = 10\npan_max = -10\n", "pan_min"),
        ("[camera\n", "not valid TOML"),
    ],
)
def test_bad_files_name_what_is_wrong(tmp_path, text, named):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=named.replace("[", r"\[")):
        load_config(path)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")


def test_set_value_checks_like_a_file():
    config = load_config(None)
    set_value(config, "sim.seed", 3)
    assert config.sim.seed == 3
    with pytest.raises(ConfigError, match="sim.seed"):
        set_value(config, "sim.seed", "three")


NUMERIC = (int, float, list[float])


def numeric_keys() -> list[tuple[str, str]]:
    """(section, key) of every int, float or list-of-numbers field of the configuration."""
    keys = []
    for section, kind in get_type_hints(Config).items():
        for key, hint in get_type_hints(kind).items():
            if hint in NUMERIC:
                keys.append((section, key))
    return keys


def test_every_numeric_key_has_a_range_or_choices():
    missing = [f"{s}.{k}" for s, k in numeric_keys() if (s, k) not in RANGES | CHOICES]
    assert not missing, f"numeric keys with no range: {missing}"
    stale = set(RANGES) - set(numeric_keys())
    assert not stale, f"ranges of keys that are not numeric fields: {stale}"


@pytest.mark.parametrize("key", sorted(RANGES), ids=".".join)
def test_ranges_are_finite_so_inf_and_nan_are_out(key):
    allowed = RANGES[key]
    assert math.isfinite(allowed.low) and math.isfinite(allowed.high) and allowed.low < allowed.high
    assert math.nan not in allowed and math.inf not in allowed and -math.inf not in allowed


def test_the_defaults_lie_in_their_ranges(tmp_path):
    path = tmp_path / "defaults.toml"
    path.write_text(dump_toml(Config()))
    assert load_config(path) == Config()


def just_outside(section: str, key: str) -> list[float]:
    """The nearest values beyond each end of the key's range (whole numbers for int keys)."""
    allowed = RANGES[section, key]
    if get_type_hints(get_type_hints(Config)[section])[key] is int:
        return [allowed.low - (not allowed.low_open), allowed.high + (not allowed.high_open)]
    below = allowed.low if allowed.low_open else math.nextafter(allowed.low, -math.inf)
    above = allowed.high if allowed.high_open else math.nextafter(allowed.high, math.inf)
    return [below, above]


@pytest.mark.parametrize("key", sorted(RANGES), ids=".".join)
def test_set_value_refuses_either_side_of_a_range_and_names_it(key):
    section, name = key
    config = Config()
    before = copy.deepcopy(config)
    for value in just_outside(section, name):
        given = [value, 45.0] if name == "fov_deg" else value
        with pytest.raises(ConfigError) as refused:
            set_value(config, f"{section}.{name}", given)
        assert f"{section}.{name} = " in str(refused.value)
        assert str(RANGES[key]) in str(refused.value)
        assert config == before  # nothing of a refused value is kept


def test_a_range_end_that_is_in_is_accepted():
    config = Config()
    set_value(config, "dashboard.port", 65535)
    set_value(config, "speech.confidence_threshold", 0)
    set_value(config, "head.pan_min", -180)
    assert (config.dashboard.port, config.speech.confidence_threshold) == (65535, 0.0)
    assert config.head.pan_min == -180.0


def test_min_must_lie_below_max_and_the_message_names_both():
    config = Config()
    with pytest.raises(ConfigError, match=r"head\.tilt_min = 30\.0 must lie below head\.tilt_max"):
        set_value(config, "head.tilt_min", 30)
    assert config.head.tilt_min == -30.0


def test_a_numeric_choice_is_named_not_a_type_error():
    with pytest.raises(ConfigError, match=r"head\.protocol = 3 is not one of 1\.0, 2\.0"):
        set_value(Config(), "head.protocol", 3)


def test_a_file_that_begins_with_a_byte_order_mark_is_read(tmp_path):
    """Some editors write one; it was 'not valid TOML (Invalid statement at line 1)'."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf[camera]\nwidth = 320\n")
    assert load_config(path).camera.width == 320
