"""Configuration values of the right type but out of range are refused where they are read,
naming the key and its range, instead of failing later (a modulo by zero, an allocation
traceback) or never (a session at NaN frames per second runs until killed); and figures
that input leaves undefined are written as JSON's null, never as NaN."""

import subprocess
import sys
import tomllib

import pytest
from eva_cli import strict_json

from app.cli import main
from app.config import ConfigError, load_config, set_value

FOUND = [
    ("[follow]\nfull_scan_every = 0\n", "follow.full_scan_every", "[1, 10000]"),
    ("[faces]\nimages_per_person = -5\n", "faces.images_per_person", "[1, 1000]"),
    ("[speech]\nconfidence_threshold = 7\n", "speech.confidence_threshold", "[0, 1]"),
    ("[head]\npan_min = nan\n", "head.pan_min", "[-180, 180]"),
    ("[head]\ntilt_max = 200\n", "head.tilt_max", "[-180, 180]"),
    ("[dashboard]\nport = 70000\n", "dashboard.port", "[1, 65535]"),
    ("[sim]\nfps = nan\n", "sim.fps", "(0, 240]"),
    ("[sim]\nfps = inf\n", "sim.fps", "(0, 240]"),
    ("[sim]\nfps = -inf\n", "sim.fps", "(0, 240]"),
    ("[camera]\nwidth = 99999999999\n", "camera.width", "[16, 8192]"),
    ("[camera]\nfov_deg = [nan, 45]\n", "camera.fov_deg", "(0, 180)"),
    ("[follow]\nr = inf\n", "follow.r", "(0, 1000000000]"),
]


@pytest.mark.parametrize("text, key, allowed", FOUND, ids=[f[1] for f in FOUND])
def test_a_file_with_a_value_out_of_range_is_refused_naming_key_and_range(
    tmp_path, text, key, allowed
):
    path = tmp_path / "eva.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as refused:
        load_config(path)
    message = str(refused.value)
    assert message.startswith(f"{path}: {key} = ") and allowed in message


@pytest.mark.parametrize("text, key, allowed", FOUND, ids=[f[1] for f in FOUND])
def test_set_value_refuses_the_same_values(text, key, allowed):
    ((section, values),) = tomllib.loads(text).items()
    ((name, value),) = values.items()
    with pytest.raises(ConfigError) as refused:
        set_value(load_config(None), f"{section}.{name}", value)
    message = str(refused.value)
    assert message.startswith(f"option: {key} = ") and allowed in message


@pytest.mark.parametrize("fps", ["nan", "inf", "0"])
def test_eva_run_with_an_unusable_fps_says_so_in_one_line_and_exits(tmp_path, fps):
    """`eva run --sim` takes its settings from --config (it has no --set); a NaN fps once
    made the session run silently until killed, so a hang fails this test by its timeout."""
    path = tmp_path / "eva.toml"
    path.write_text(f"[sim]\nfps = {fps}\n")
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "run", "--sim", "--config", str(path)],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=60,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "sim.fps" in lines[0] and "(0, 240]" in lines[0]


def test_eval_speech_on_a_header_only_manifest_writes_json_with_null_figures(tmp_path, capsys):
    """Not a configuration value, but the same kind of bad input: with no file, no accuracy
    or speed is defined, and NaN (what it wrote) is no JSON."""
    pytest.importorskip("pocketsphinx")
    manifest, out = tmp_path / "m.csv", tmp_path / "scores.json"
    manifest.write_text("file,transcript\n", encoding="utf-8")
    argv = ["eval", "speech", "--manifest", str(manifest), "--engine", "pocketsphinx"]
    assert main([*argv, "--json", str(out)]) == 0
    scores = strict_json(out.read_text(encoding="utf-8"))
    assert scores["utterances"] == 0 and scores["commands"] == 0
    assert scores["intent_accuracy"] is None and scores["rtf"] is None
    assert scores["latency_ms_p95"] is None
    assert strict_json(capsys.readouterr().out) == scores


@pytest.mark.parametrize(
    ("token", "why"),
    [(" " * 16, "it holds a space"), ("x" * 15, "at least 16 characters; it has 15")],
)
def test_a_weak_dashboard_token_is_refused_when_the_file_is_read(tmp_path, token, why):
    path = tmp_path / "eva.toml"
    path.write_text(f'[dashboard]\ntoken = "{token}"\n')
    with pytest.raises(ConfigError, match=f"dashboard.token .*{why}"):
        load_config(path)
    assert load_config(None).dashboard.token == ""  # empty: one is generated at start
