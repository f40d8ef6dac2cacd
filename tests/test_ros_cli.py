"""`eva run --ros` refusing to start, in words: without cyclonedds it names the extra to
install, and a bad [ros] setting names its key. Neither needs DDS, so neither skips
without it."""

import subprocess
import sys

import pytest
from eva_cli import run_eva

CONFIG = '[speaker]\nkind = "transcript"\n[objects]\ndepth = "none"\n'


def test_without_cyclonedds_ros_names_the_extra(tmp_path):
    """A child in which `import cyclonedds` fails, as where the extra is not installed."""
    (tmp_path / "eva.toml").write_text(CONFIG)
    hide = (
        "import sys; sys.modules['cyclonedds'] = None; from app.cli import main; "
        "sys.exit(main(sys.argv[1:]))"
    )
    args = ["run", "--sim", "--ros", "--config", str(tmp_path / "eva.toml"), "--commands", "-"]
    result = subprocess.run(
        [sys.executable, "-c", hide, *args],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert result.returncode == 2
    assert "cyclonedds is not installed (pip install 'eva-robot-head[ros]')" in result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize(
    ("setting", "said"),
    [
        (
            '[ros]\nnamespace = "/2eva"\n',
            "ros.namespace = '/2eva': each part must start with a letter",
        ),
        ("[ros]\ncamera_hz = 0\n", "ros.camera_hz = 0.0: must lie in (0, 30]"),
    ],
)
def test_a_bad_ros_setting_is_named_and_eva_does_not_start(tmp_path, setting, said):
    (tmp_path / "eva.toml").write_text('[speaker]\nkind = "transcript"\n' + setting)
    result = run_eva(
        "run", "--sim", "--ros", "--config", tmp_path / "eva.toml", "--commands", "-", timeout=120
    )
    assert result.returncode == 2
    assert said in result.stderr
    assert "Traceback" not in result.stderr
