"""`eva objects ...` and `eva eval segmentation|objects` print JSON every parser reads: a
figure nothing defined (the mean IoU of no object) is null, never NaN."""

import numpy as np
from eva_cli import strict_json

from app.cli import main
from perception.pointcloud import Cloud, write_pcd


def test_eval_segmentation_of_clouds_with_no_object_gives_a_null_mean(tmp_path, capsys):
    rng = np.random.default_rng(0)
    xz = rng.uniform([-0.4, 0.5], [0.4, 1.2], size=(5_000, 2))
    table = np.column_stack([xz[:, 0], np.full(len(xz), 0.3), xz[:, 1]]).astype(np.float32)
    write_pcd(Cloud(table, labels=np.ones(len(table), np.uint32)), tmp_path / "table.pcd")
    out = tmp_path / "r.json"
    code = main(["eval", "segmentation", "--clouds", str(tmp_path), "--json", str(out)])
    stdout = capsys.readouterr().out
    assert code == 0
    expected = {"clouds": 1, "objects": 0, "mean_object_iou": None}
    assert strict_json(stdout) == strict_json(out.read_text()) == expected
