"""Configuration: defaults, TOML overrides, and errors that name the bad key or value."""

import pytest

from app.config import ConfigError, dump_toml, load_config, set_value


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
