"""The `eva` command line: run, diagram, config show, its answers to bad input, and what it
imports before a command runs."""

import os
import subprocess
import sys

import pytest
from eva_cli import run_eva

from app.cli import main


def test_run_sim_skips_garbage_lines_and_answers_the_rest(tmp_path):
    commands = tmp_path / "commands.txt"
    commands.write_bytes(
        b"0.5 hello\n12:xx follow me\n\xff\xfe garbage\n1.5 what is the weather\n2.5 goodbye\n"
    )
    result = run_eva("run", "--sim", "--commands", str(commands), "--config", _transcript(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "commands.txt:2:" in result.stderr and "commands.txt:3:" in result.stderr
    assert "Eva: Hello, I am Eva." in result.stdout
    assert "Eva: Sorry, please say that again." in result.stdout
    assert "Eva: Goodbye!" in result.stdout


def test_missing_camera_index_fails_start_with_one_clear_message(tmp_path):
    config = tmp_path / "eva.toml"
    config.write_text('[camera]\nsource = "97"\n[speaker]\nkind = "transcript"\n')
    commands = tmp_path / "c.txt"
    commands.write_text("hello\n")
    result = run_eva("run", "--config", str(config), "--commands", str(commands))
    assert result.returncode == 2
    assert "camera 97" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_file_that_is_not_a_video_fails_start_cleanly(tmp_path):
    fake = tmp_path / "holiday.mp4"
    fake.write_text("this is not a video\n" * 50)
    config = tmp_path / "eva.toml"
    config.write_text(f'[camera]\nsource = "{fake}"\n[speaker]\nkind = "transcript"\n')
    commands = tmp_path / "c.txt"
    commands.write_text("hello\n")
    result = run_eva("run", "--config", str(config), "--commands", str(commands))
    assert result.returncode == 2
    assert "holiday.mp4" in result.stderr and "video" in result.stderr
    assert "Traceback" not in result.stderr


def test_run_on_an_image_folder_without_servos(tmp_path):
    import cv2
    import numpy as np

    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(200):
        cv2.imwrite(str(folder / f"{i:04d}.png"), np.full((480, 640, 3), i % 255, np.uint8))
    config = tmp_path / "eva.toml"
    config.write_text(f'[camera]\nsource = "{folder}"\n[speaker]\nkind = "transcript"\n')
    commands = tmp_path / "c.txt"
    commands.write_text("0.2 follow me\n0.6 stop\n0.8 goodbye\n")
    result = run_eva("run", "--config", str(config), "--commands", str(commands))
    assert result.returncode == 0, result.stderr
    assert "Eva: OK, I stopped." in result.stdout


def test_missing_command_file_is_named(tmp_path, capsys):
    assert main(["run", "--sim", "--commands", str(tmp_path / "nope.txt")]) == 2
    assert "nope.txt" in capsys.readouterr().err


def test_config_show_prints_effective_values(tmp_path, capsys):
    config = tmp_path / "eva.toml"
    config.write_text("[sim]\nseed = 42\n")
    assert main(["config", "show", "--config", str(config)]) == 0
    out = capsys.readouterr().out
    assert "[sim]\nseed = 42" in out and "[camera]" in out and 'source = "0"' in out


def test_config_show_names_a_wrong_key(tmp_path, capsys):
    config = tmp_path / "eva.toml"
    config.write_text("[camera]\nresolution = 3\n")
    assert main(["config", "show", "--config", str(config)]) == 2
    assert "camera.resolution" in capsys.readouterr().err


def test_diagram_mermaid_lists_every_state(capsys):
    assert main(["diagram", "--format", "mermaid"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("stateDiagram-v2")
    for state in ("start", "main", "response", "follow_face", "end"):
        assert f"as {state}" in out
    assert "follow_face --> response" in out


@pytest.mark.parametrize("graphviz", [True, False], ids=["graphviz", "without-graphviz"])
def test_diagram_svg(tmp_path, monkeypatch, graphviz):
    import shutil

    if graphviz and shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed (apt-get install graphviz)")
    if not graphviz:
        monkeypatch.setenv("PATH", str(tmp_path))  # no dot on this PATH
    out = tmp_path / "chart.svg"
    assert main(["diagram", "--format", "svg", "--output", str(out)]) == 0
    text = out.read_text()
    for state in ("start", "main", "response", "follow_face", "end"):
        assert f"<title>{state}</title>" in text


def _transcript(tmp_path):
    config = tmp_path / "transcript.toml"
    config.write_text('[speaker]\nkind = "transcript"\n')
    return str(config)


# Each of these takes 0.1 to 1.5 s to import here; `eva --help` took 1.1 s with them.
HEAVY = (
    "numpy",
    "cv2",
    "scipy",
    "sklearn",
    "numba",
    "trimesh",
    "statemachine",
    "faster_whisper",
    "ctranslate2",
)


def _modules_loaded_by(code: str, env: dict | None = None) -> list[str]:
    """The HEAVY modules a fresh interpreter has imported after running `code`."""
    check = f"{code}\nimport sys\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    result = subprocess.run(
        [sys.executable, "-c", check], capture_output=True, text=True, timeout=60, env=env
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.split()


def test_building_the_parser_imports_no_heavy_library():
    assert _modules_loaded_by("import app.cli\napp.cli.make_parser()") == []


def test_people_list_imports_neither_opencv_nor_numpy(tmp_path):
    argv = ["people", "list", "--data-dir", str(tmp_path)]
    code = f"from app.cli import main\nassert main({argv!r}) == 0"
    assert _modules_loaded_by(code) == []


def test_commands_run_with_one_blas_thread(tmp_path):
    """main() limits BLAS for the numpy a handler imports after it, as the limit did when
    cli.py imported numpy itself."""
    blas = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS", "OMP_NUM_THREADS")
    env = {k: v for k, v in os.environ.items() if k not in blas}
    code = (
        "from app.cli import main\n"
        f"assert main(['people', 'list', '--data-dir', {str(tmp_path)!r}]) == 0\n"
        "import numpy, threadpoolctl\n"
        "threads = [i['num_threads'] for i in threadpoolctl.threadpool_info()"
        " if i['user_api'] == 'blas']\n"
        "assert threads and set(threads) == {1}, threads\n"
    )
    assert _modules_loaded_by(code, env) == ["numpy"]


def test_choices_written_out_in_the_parser_agree_with_their_modules():
    from app.commands import faces_eval, head, objects, speech, tracking
    from hardware.dynamixel import MODELS
    from perception.face_crops import ILLUMINATION
    from perception.multi_tracker import TRACKERS
    from perception.object_classifier import STRETCHES
    from perception.recognizer import METHODS
    from perception.render_views import ViewSettings
    from speech.commands import LANGUAGES

    assert faces_eval.METHODS == METHODS
    assert faces_eval.ILLUMINATION == ILLUMINATION
    assert head.MODELS == tuple(MODELS)
    assert tracking.TRACKERS == tuple(TRACKERS)
    assert objects.STRETCHES == STRETCHES
    assert objects.POSES == ViewSettings.poses
    assert speech.LANGUAGES == LANGUAGES


def test_main_called_in_process_leaves_the_callers_sigterm_handler(capsys):
    """main() takes SIGTERM as Ctrl-C while it runs; a caller (a test run, a script) gets
    its own handler back."""
    import signal

    def mine(signum, frame):
        pass

    before = signal.signal(signal.SIGTERM, mine)
    try:
        assert main(["config", "show"]) == 0
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, before)
