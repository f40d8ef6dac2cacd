"""Our ESF against PCL's own pcl::ESFEstimation (skips where PCL's headers are absent).

PCL reseeds from the clock, so two PCL runs on one cloud differ by an L1 distance of
about 0.05-0.08; ours must sit as close to PCL as PCL sits to itself.
"""

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from perception.esf import EsfSettings, esf
from perception.pointcloud import Cloud, write_pcd
from perception.procedural_objects import make_object
from perception.render_views import ViewSettings, render_views

SOURCE = Path(__file__).resolve().parents[1] / "benchmarks" / "pcl_esf" / "esf_ref.cpp"


def pcl_flags() -> list[str] | None:
    if shutil.which("pkg-config") is None or shutil.which("g++") is None:
        return None
    run = subprocess.run(
        ["pkg-config", "--cflags", "--libs", "pcl_features", "pcl_io"],
        capture_output=True,
        text=True,
    )
    return run.stdout.split() if run.returncode == 0 else None


FLAGS = pcl_flags()
pytestmark = pytest.mark.skipif(FLAGS is None, reason="PCL (libpcl-dev) is not installed")


@pytest.fixture(scope="module")
def pcl_esf(tmp_path_factory):
    binary = tmp_path_factory.mktemp("pcl") / "esf_ref"
    subprocess.run(
        ["g++", "-O2", "-std=c++17", str(SOURCE), "-o", str(binary), *FLAGS],
        check=True,
        capture_output=True,
        timeout=240,
    )
    return binary


def test_our_esf_is_as_close_to_pcl_as_pcl_is_to_itself(pcl_esf, tmp_path):
    view = max(render_views(make_object("mug"), ViewSettings(views=4, seed=2)), key=len)
    path = tmp_path / "view.pcd"
    write_pcd(Cloud(view.points), path)
    # a third argument makes the program wait a second between runs: PCL seeds from time()
    out = subprocess.run(
        [str(pcl_esf), str(path), "3", "reseed"], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    pcl = [np.array(line.split(), float) for line in out if not line.startswith("ms")]
    ours = [esf(view.points, EsfSettings(seed=s)) for s in range(3)]
    pcl_spread = np.mean([np.abs(pcl[i] - pcl[j]).sum() for i, j in ((0, 1), (0, 2), (1, 2))])
    to_pcl = np.mean([np.abs(o - p).sum() for o in ours for p in pcl])
    assert pcl_spread > 0.0  # the runs really were reseeded
    assert to_pcl < 1.3 * pcl_spread + 0.01
    # and the means agree far better than single runs do
    assert np.abs(np.mean(ours, 0) - np.mean(pcl, 0)).sum() < pcl_spread
