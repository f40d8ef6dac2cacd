"""`eva eval faces` on a folder of people with files it cannot use: each is named, the rest
is scored, and a folder with too little left fails with one clear message."""

import cv2
import numpy as np

from app.cli import main


def person(folder, images, seed):
    """`images` grey 64 x 64 PNGs of their own texture (the crops of one 'person')."""
    folder.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (64, 64))
    for k in range(images):
        noisy = np.clip(base + rng.normal(0, 8, base.shape), 0, 255).astype(np.uint8)
        cv2.imwrite(str(folder / f"{k}.png"), noisy)


def left_out(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("left out ")]


def run(capsys, root):
    argv = ["eval", "faces", "--dataset", str(root), "--method", "lbph", "--seeds", "1"]
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_eval_faces_names_each_file_it_left_out_and_scores_the_rest(tmp_path, capsys):
    for k, name in enumerate(("anna", "ben", "cleo")):
        person(tmp_path / name, 4, k)
    png = (tmp_path / "anna" / "0.png").read_bytes()
    (tmp_path / "anna" / "cut.png").write_bytes(png[: len(png) // 2])
    (tmp_path / "ben" / "notes.txt").write_text("ben, summer\n")
    person(tmp_path / "dora", 1, 3)
    (tmp_path / "dora" / "photo.jpg").write_text("not a photo\n")
    (tmp_path / "README").write_text("four people\n")  # beside the people: not theirs
    code, out, err = run(capsys, tmp_path)
    assert code == 0, err
    assert out.startswith("  lbph: accuracy")
    assert left_out(err) == [
        f"left out {tmp_path / 'anna' / 'cut.png'}: not a readable image"
        " (its PNG data is damaged or cut short)",
        f"left out {tmp_path / 'ben' / 'notes.txt'}: not an image file"
        " (.bmp, .jpeg, .jpg, .pgm, .png, .tif, .tiff)",
        f"left out {tmp_path / 'dora' / 'photo.jpg'}: not a readable image"
        " (its content is not PNG, JPEG, BMP, TIFF, WebP or PBM/PGM/PPM)",
        f"left out {tmp_path / 'dora'}: fewer than 2 usable images (1); person left out",
    ]
    assert f"4 left out of {tmp_path}" in err


def test_eval_faces_with_too_few_usable_people_names_them_and_fails(tmp_path, capsys):
    person(tmp_path / "anna", 3, 0)
    for name in ("ben", "cleo"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "0.png").write_text("not an image\n")
    code, out, err = run(capsys, tmp_path)
    assert code == 2 and out == ""
    assert len(left_out(err)) == 4 and f"4 left out of {tmp_path}" in err
    assert err.splitlines()[-1] == (
        f"eva: face data set {tmp_path}: needs two or more folders with 2+ images each"
    )
