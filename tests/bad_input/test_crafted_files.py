"""Crafted input files (image bombs, lying WAV headers, manifests that are not UTF-8, PCDs
with bad headers): each gets one message naming the file and what is wrong, a non-zero exit
where a command refuses it, no traceback, no allocation of what the header claims, and
nothing already stored is lost."""

import hashlib
import importlib.util
import json
import shutil
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from eva_cli import peak_memory, strict_json
from stored import database

from app.cli import main
from facedb.store import FILE_NAME
from hardware.image_files import MAX_IMAGE_PIXELS, ImageFileError, read_image

LIMIT = f"is more than the limit of {MAX_IMAGE_PIXELS} pixels"


def eva(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def eva_process(*args):
    """`eva ARGS` in a child: (exit code, stdout, stderr, its peak resident memory in MB)."""
    return peak_memory([sys.executable, "-m", "app.cli", *args])


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# -- images: the size is read from the header and checked before anything is decoded -----


def png(width, height):
    """A grey PNG of `width` x `height` black pixels: 16000 x 16000 compress to 250 kB."""

    def chunk(kind, body):
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    packer, row = zlib.compressobj(9), b"\0" * (width + 1)
    pixels = b"".join(packer.compress(row) for _ in range(height)) + packer.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", pixels) + chunk(b"IEND", b"")
    )


def jpeg_claiming(width, height, progressive=False):
    """A real 64x64 JPEG whose frame header (SOF0, or SOF2) says `width` x `height`."""
    flags = [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)]
    ok, data = cv2.imencode(".jpg", np.full((64, 64), 128, np.uint8), flags)
    data = bytearray(data.tobytes())
    sof = data.index(b"\xff\xc2" if progressive else b"\xff\xc0")
    data[sof + 5 : sof + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def bmp_claiming(width, height):
    return b"BM" + struct.pack("<IHHIIiiHHII", 54, 0, 0, 54, 40, width, -height, 1, 24, 0, 0)


def tiff_claiming(width, height):
    entries = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, 8), (262, 3, 1, 1)]
    ifd = struct.pack("<H", len(entries)) + b"".join(struct.pack("<HHII", *e) for e in entries)
    return b"II*\x00" + struct.pack("<I", 8) + ifd + b"\0\0\0\0"


def webp_claiming(width, height):
    vp8x = (
        struct.pack("<I", 0)
        + (width - 1).to_bytes(3, "little")
        + (height - 1).to_bytes(3, "little")
    )
    body = b"WEBP" + b"VP8X" + struct.pack("<I", len(vp8x)) + vp8x
    return b"RIFF" + struct.pack("<I", len(body)) + body


BOMBS = {
    "bomb.png": (lambda: png(16000, 16000), "16000x16000"),
    "bomb.jpg": (lambda: jpeg_claiming(8000, 8000), "8000x8000"),
    "progressive.jpg": (lambda: jpeg_claiming(9000, 9000, progressive=True), "9000x9000"),
    "bomb.bmp": (lambda: bmp_claiming(30000, 30000), "30000x30000"),
    "bomb.tif": (lambda: tiff_claiming(50000, 50000), "50000x50000"),
    "bomb.webp": (lambda: webp_claiming(16000, 16000), "16000x16000"),
    "bomb.pgm": (lambda: b"P5\n# big\n20000 20000\n255\n", "20000x20000"),
}


@pytest.mark.parametrize("name", BOMBS)
def test_an_image_whose_header_claims_too_many_pixels_is_refused_naming_file_and_size(
    tmp_path, name
):
    make, size = BOMBS[name]
    path = tmp_path / name
    path.write_bytes(make())
    with pytest.raises(ImageFileError) as refused:
        read_image(path, cv2.IMREAD_GRAYSCALE)
    assert str(refused.value) == f"{path}: {size} pixels {LIMIT}"


def test_the_header_size_is_the_size_the_decoder_reads_for_every_kind(tmp_path):
    """The headers are read right: each kind written by OpenCV gives its true size, and a
    limit one pixel below it refuses the image."""
    image = np.random.default_rng(0).integers(0, 255, (37, 53, 3), dtype=np.uint8)
    for suffix in (".png", ".jpg", ".bmp", ".tif", ".webp", ".pgm", ".ppm", ".pbm"):
        path = tmp_path / f"small{suffix}"
        assert cv2.imwrite(str(path), image[..., 0] if suffix in (".pgm", ".pbm") else image)
        assert read_image(path).shape == (37, 53, 3)
        with pytest.raises(ImageFileError, match="53x37 pixels is more than the limit of 1960"):
            read_image(path, max_pixels=53 * 37 - 1)


@pytest.mark.parametrize(
    "data, why",
    [
        (b"", "the file is empty"),
        (b"GIF89a", "its content is not PNG, JPEG, BMP, TIFF, WebP or PBM/PGM/PPM"),
        (png(10, 10)[:20], "PNG header: cut short"),
        (b"\xff\xd8\xff\xda\x00\x02", "JPEG header: no frame header before the image data"),
        (b"\xff\xd8\xff\xe0\x00", "JPEG header: cut short"),
        (b"MM\x00*\x00\x00\x00\x08\x00\x00", "TIFF header: the first directory gives no width"),
        (png(100, 100)[:-40], "its PNG data is damaged or cut short"),
    ],
)
def test_a_damaged_image_says_what_is_wrong_in_words(tmp_path, capfd, data, why):
    path = tmp_path / "x.png"
    path.write_bytes(data)
    with pytest.raises(ImageFileError) as refused:
        read_image(path)
    assert str(refused.value).startswith(f"{path}: not a readable image (")
    assert why in str(refused.value)
    assert capfd.readouterr().err == ""  # no OpenCV warning beside it


def test_people_add_refuses_a_folder_with_a_png_bomb_without_decoding_it(tmp_path, capsys):
    """250 kB claiming 16000x16000: the old code decoded 256 MB and its face detector took
    12 GB. Now the child stays within what adding the good crops alone takes; one bad
    image refuses the folder (as an unreadable one always did) and the database is as it was.
    """
    data, photos = tmp_path / "data", tmp_path / "photos"
    photos.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        cv2.imwrite(str(photos / f"{i}.png"), rng.integers(0, 255, (100, 100), dtype=np.uint8))
    code, _, err, good_mb = eva_process(
        "people", "add", "Anna", "--from-dir", photos, "--cropped", "--data-dir", data
    )
    assert code == 0, err
    before = database(data)
    (photos / "3.png").write_bytes(png(16000, 16000))
    hashes = {p.name: sha(p) for p in photos.iterdir()}
    code, out, err, bomb_mb = eva_process(
        "people", "add", "Bob", "--from-dir", photos, "--cropped", "--data-dir", data
    )
    assert code == 2
    assert err == f"eva: {photos / '3.png'}: 16000x16000 pixels {LIMIT}\n"
    assert "Traceback" not in out + err
    assert bomb_mb < good_mb + 64  # 16000 x 16000 grey pixels alone would be 256 MB
    assert database(data) == before
    assert {p.name: sha(p) for p in photos.iterdir()} == hashes


def test_the_pixel_limit_is_the_configured_one(tmp_path, capsys):
    """limits.max_image_pixels: a 2000x1000 photo passes the default and is refused by a
    limit of 1.5 megapixels, for people add and for an image-folder camera built from it."""
    from app.config import load_config
    from app.devices import build

    photos, data = tmp_path / "photos", tmp_path / "data"
    photos.mkdir()
    cv2.imwrite(str(photos / "0.png"), np.zeros((1000, 2000), np.uint8))
    config = tmp_path / "eva.toml"
    config.write_text(f'[limits]\nmax_image_pixels = 1500000\n[camera]\nsource = "{photos}"\n')
    add = ["people", "add", "Anna", "--from-dir", photos, "--cropped", "--data-dir", data]
    code, _, err = eva(capsys, *add, "--config", config)
    assert code == 2
    limit = "is more than the limit of 1500000 pixels"
    assert err == f"eva: {photos / '0.png'}: 2000x1000 pixels {limit}\n"
    assert not (data / FILE_NAME).exists() or database(data) == []
    assert eva(capsys, *add)[0] == 0  # the default limit takes it
    camera = build(load_config(config), simulated=False).robot.camera
    cv2.imwrite(str(photos / "1.png"), np.full((48, 64, 3), 7, np.uint8))
    camera.open()  # the photo is skipped, the small frame played
    assert camera.read().image.shape == (48, 64, 3)
    camera.close()


def test_eval_faces_leaves_out_a_jpeg_bomb_and_scores_the_rest(tmp_path, capsys):
    rng = np.random.default_rng(1)
    for name in ("anna", "ben"):
        (tmp_path / name).mkdir()
        base = rng.integers(0, 256, (64, 64))
        for k in range(4):
            noisy = np.clip(base + rng.normal(0, 8, base.shape), 0, 255).astype(np.uint8)
            cv2.imwrite(str(tmp_path / name / f"{k}.png"), noisy)
    bomb = tmp_path / "ben" / "huge.jpg"
    bomb.write_bytes(jpeg_claiming(8000, 8000))
    code, out, err = eva(
        capsys, "eval", "faces", "--dataset", tmp_path, "--method", "lbph", "--seeds", "1"
    )
    assert code == 0, err
    assert f"left out {bomb}: 8000x8000 pixels {LIMIT}" in err.splitlines()
    assert out.startswith("  lbph: accuracy")


def test_an_image_folder_camera_skips_a_bomb_and_plays_the_other_frames(tmp_path, caplog):
    from hardware.opencv_camera import OpenCVCamera

    for i in range(2):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.full((48, 64, 3), 50 * i, np.uint8))
    (tmp_path / "0a.png").write_bytes(png(16000, 16000))  # between the two
    camera = OpenCVCamera(str(tmp_path))
    camera.open()
    frames = [camera.read().image for _ in range(2)]
    camera.close()
    assert [f.shape for f in frames] == [(48, 64, 3)] * 2
    assert [int(f[0, 0, 0]) for f in frames] == [0, 50]
    assert f"skipping {tmp_path / '0a.png'}: 16000x16000 pixels {LIMIT}" in caplog.text


def test_eval_tracking_names_a_bomb_frame_and_exits_2(tmp_path, capsys):
    from tests.test_tracking_eval import write_sequence

    write_sequence(tmp_path / "seq")
    frame = tmp_path / "seq" / "img" / "0002.jpg"
    frame.write_bytes(jpeg_claiming(8000, 8000))
    code, _, err = eva(capsys, "eval", "tracking", "--sequence", tmp_path / "seq")
    assert code == 2
    assert f"frame {frame}: 8000x8000 pixels {LIMIT}" in err
    assert "Traceback" not in err


# -- WAV: the header is checked before the samples are read or resampled ------------------


def wav_bytes(rate=16000, channels=1, width=2, frames=1600, data=None, claims=None):
    """A PCM WAV whose header says `rate`, `channels`, `width` and a data size of `claims`
    bytes (default: what it holds) over `data` (default: `frames` frames of a small ramp)."""
    if data is None:
        data = (np.arange(frames * channels) % 200).astype(f"<i{width}").tobytes()
    fmt = struct.pack("<HHIIHH", 1, channels, rate, 0, channels * width, 8 * width)
    size = len(data) if claims is None else claims
    body = b"WAVE" + b"fmt " + struct.pack("<I", 16) + fmt + b"data" + struct.pack("<I", size)
    body += data
    return b"RIFF" + struct.pack("<I", len(body)) + body


BAD_WAVS = {
    "one_hz.wav": (wav_bytes(rate=1), "claims 1 Hz; only 1000 to 384000 Hz is read"),
    "giga_hz.wav": (wav_bytes(rate=4_000_000_000), "claims 4000000000 Hz"),
    "no_channels.wav": (wav_bytes(channels=0), "is not a PCM WAV file (bad # of channels)"),
    "nine_channels.wav": (wav_bytes(channels=9), "claims 9 channels; at most 8 are read"),
    "five_bytes.wav": (wav_bytes(width=5, data=b"\0" * 50), "has 40-bit samples"),
    # the header promises 50000 frames; an odd byte count was numpy's "buffer size must be
    # a multiple of element size"
    "truncated.wav": (
        wav_bytes(data=b"\1" * 1601, claims=100_000),
        "is truncated: the header promises 50000 frames, the file holds 800",
    ),
    "two_hours.wav": (
        wav_bytes(rate=1000, width=1, data=b"\x80" * 3_601_000),
        "lasts 3601 s; at most 3600 s are read",
    ),
}


@pytest.mark.parametrize("name", BAD_WAVS)
def test_a_wav_header_out_of_bounds_is_refused_naming_the_file(tmp_path, name):
    from speech.audio import AudioError, read_wav

    data, why = BAD_WAVS[name]
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(AudioError) as refused:
        read_wav(path)
    assert str(refused.value).startswith(f"audio file {str(path)!r} ")
    assert why in str(refused.value)


def test_a_streamed_wav_whose_length_was_never_filled_in_is_read_to_its_end(tmp_path):
    from speech.audio import read_wav

    path = tmp_path / "piped.wav"
    path.write_bytes(wav_bytes(frames=1600, claims=0xFFFFFFFF))
    assert len(read_wav(path)) == 1600


needs_speech = pytest.mark.skipif(
    shutil.which("espeak-ng") is None or importlib.util.find_spec("pocketsphinx") is None,
    reason="needs espeak-ng and pocketsphinx",
)


def spoken(path, text):
    subprocess.run(["espeak-ng", "-w", str(path), text], check=True)
    return path


@needs_speech
def test_eval_speech_leaves_out_each_lying_wav_and_scores_the_rest(tmp_path, capsys):
    spoken(tmp_path / "stop.wav", "stop")
    rows = ["file,transcript", "stop.wav,STOP"]
    for name, (data, _) in BAD_WAVS.items():
        (tmp_path / name).write_bytes(data)
        rows.append(f"{name},STOP")
    manifest = tmp_path / "m.csv"
    manifest.write_text("\n".join(rows) + "\n", encoding="utf-8")
    code, out, err = eva(
        capsys, "eval", "speech", "--manifest", manifest, "--engine", "pocketsphinx"
    )
    assert code == 0, err
    assert json.loads(out)["utterances"] == 1
    left_out = [line for line in err.splitlines() if line.startswith("left out ")]
    assert len(left_out) == len(BAD_WAVS)
    for (name, (_, why)), line in zip(BAD_WAVS.items(), left_out, strict=True):
        assert line.startswith(f"left out audio file {str(tmp_path / name)!r} ") and why in line
    assert f"{len(BAD_WAVS)} left out of {manifest}" in err
    assert "Traceback" not in err


@needs_speech
def test_listen_refuses_a_1_hz_wav_before_resampling_it(tmp_path):
    """20000 frames at 1 Hz were resampled to 320 million samples at 16 kHz (2.5 GB of
    floats); now the child takes no more memory than listening to a real WAV."""
    good = spoken(tmp_path / "stop.wav", "stop")
    code, out, err, good_mb = eva_process("listen", "--engine", "pocketsphinx", "--wav", good)
    assert code == 0, err
    bomb = tmp_path / "one_hz.wav"
    bomb.write_bytes(wav_bytes(rate=1, frames=20000))
    code, out, err, bomb_mb = eva_process("listen", "--engine", "pocketsphinx", "--wav", bomb)
    assert code == 2
    assert f"eva: audio file {str(bomb)!r} claims 1 Hz" in err
    assert "Traceback" not in err
    assert bomb_mb < good_mb + 64


# -- text files that are not UTF-8: the file, the line, and that -------------------------


@needs_speech
def test_eval_speech_names_the_line_of_a_latin_1_manifest(tmp_path, capsys):
    spoken(tmp_path / "stop.wav", "stop")
    manifest = tmp_path / "m.csv"
    manifest.write_bytes("file,transcript\nstop.wav,STOP\nstop.wav,café\n".encode("latin-1"))
    code, out, err = eva(
        capsys, "eval", "speech", "--manifest", manifest, "--engine", "pocketsphinx"
    )
    assert code == 2
    assert err.splitlines()[-1] == (
        f"eva: manifest {str(manifest)!r} line 3: is not UTF-8 text (byte 0xe9); save it as UTF-8"
    )
    assert "Traceback" not in err and out == ""


def test_a_manifest_saved_with_a_byte_order_mark_has_its_columns(tmp_path):
    from speech.evaluate import read_manifest

    manifest = tmp_path / "m.csv"
    manifest.write_text("file,transcript\nstop.wav,STOP\n", encoding="utf-8-sig")
    assert read_manifest(manifest) == [(tmp_path / "stop.wav", "STOP")]


def test_eval_tracking_quotes_a_ground_truth_line_that_is_not_utf_8(tmp_path, capsys):
    from tests.test_tracking_eval import write_sequence

    write_sequence(tmp_path / "seq")
    truth = tmp_path / "seq" / "groundtruth_rect.txt"
    lines = truth.read_bytes().splitlines()
    lines[1] = b"10,20,30,4\xb5"  # a Latin-1 micro sign
    truth.write_bytes(b"\n".join(lines) + b"\n")
    code, _, err = eva(capsys, "eval", "tracking", "--sequence", tmp_path / "seq")
    assert code == 2
    assert f"{truth} line 2: expected 'x,y,w,h' (4 numbers), got '10,20,30,4\ufffd'" in err
    assert "codec" not in err and "Traceback" not in err


# -- eval faces: figures no face defined are JSON's null, input out of range is named ------


def noise_people(root, names, images=4):
    rng = np.random.default_rng(2)
    for name in names:
        (root / name).mkdir(parents=True)
        base = rng.integers(0, 256, (64, 64))
        for k in range(images):
            noisy = np.clip(base + rng.normal(0, 8, base.shape), 0, 255).astype(np.uint8)
            cv2.imwrite(str(root / name / f"{k}.png"), noisy)


def test_eval_faces_json_is_strict_and_far_is_null_without_strangers(tmp_path, capsys):
    noise_people(tmp_path / "people", ("anna", "ben", "cleo"))
    out_json = tmp_path / "faces.json"
    code, out, err = eva(
        capsys,
        "eval",
        "faces",
        "--dataset",
        tmp_path / "people",
        "--method",
        "lbph",
        "--seeds",
        "1",
        "--json",
        out_json,
    )
    assert code == 0, err
    assert strict_json(out_json.read_text())["methods"]["lbph"]["open_set"]["far"] is None
    assert "far -  train" in out  # was 'far 0.000': no stranger was ever accepted or not


def test_eval_faces_far_is_null_when_no_stranger_face_was_found():
    """The stranger's images held no face (--detect): far was np.mean([]), NaN in the JSON."""
    from app.commands.faces_eval import evaluate

    rng = np.random.default_rng(3)
    people = {
        n: [rng.integers(0, 256, (64, 64), dtype=np.uint8) for _ in range(4)]
        for n in ("anna", "ben", "cleo")
    }
    people["zed"] = [None] * 4
    names = sorted(people)
    seed = next(
        s
        for s in range(100)
        if np.random.default_rng(s).choice(names, 1, replace=False)[0] == "zed"
    )
    figures = evaluate(people, "lbph", seeds=1, strangers=1, first_seed=seed)["figures"]
    assert figures["open_set"]["far"] is None
    json.dumps(figures, allow_nan=False)


def test_eval_faces_with_negative_strangers_says_so_in_words(tmp_path, capsys):
    noise_people(tmp_path, ("anna", "ben", "cleo"))
    code, _, err = eva(
        capsys, "eval", "faces", "--dataset", tmp_path, "--method", "lbph", "--strangers=-1"
    )
    assert code == 2
    assert err.splitlines()[-1] == "eva: --strangers -1: the people held out are 0 or more"


# -- PCD: the header is checked in words before pypcd4 reads what it claims ---------------

PCD = (
    "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
    "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n"
)
POINTS = "0 0 1\n1 0 1\n0 1 1\n"


def compressed_claiming(unpacked):
    head = PCD.replace("DATA ascii", "DATA binary_compressed").encode()
    return head + struct.pack("<II", 4, unpacked) + b"\0" * 4


BAD_PCDS = {
    "sizes": (
        PCD.replace("SIZE 4 4 4", "SIZE 4 4") + POINTS,
        "the FIELDS line names 3 fields but SIZE gives 2",
    ),
    "type": (
        PCD.replace("TYPE F F F", "TYPE F F Q") + POINTS,
        "field 'z' is of TYPE 'Q' and SIZE 4, which PCD has not",
    ),
    "width": (
        PCD.replace("WIDTH 3", "WIDTH -5") + POINTS,
        "WIDTH '-5' is not a whole number of 0 or more",
    ),
    "points": (
        PCD.replace("POINTS 3", "POINTS 99999999999") + POINTS,
        "WIDTH 3 x HEIGHT 1 is 3 points but POINTS 99999999999",
    ),
    "data": (
        PCD.replace("DATA ascii", "DATA zip") + POINTS,
        "DATA 'zip' is not ascii, binary or binary_compressed",
    ),
    "count": (
        PCD.replace("COUNT 1 1 1", "COUNT 1 1 0") + POINTS,
        "COUNT '0' is not a whole number of 1 or more",
    ),
    "xyz": (
        PCD.replace("FIELDS x y z", "FIELDS x y q") + POINTS,
        "it has no x, y and z fields (its fields: x y q)",
    ),
    "empty": ("", "the file is empty"),
    "no_header": ("0 0 1\n", "line 1 starts with '0', which is no PCD header field"),
    "latin_1": (
        PCD.replace("FIELDS x y z", "FIELDS x y z é") + POINTS,
        "line 3 of its header is not text",
    ),
    "text_points": (PCD + "a b c\n", "could not convert string 'a' to float32"),
    "binary": (
        PCD.replace("WIDTH 3", "WIDTH 9000000")
        .replace("POINTS 3", "POINTS 9000000")
        .replace("ascii", "binary")
        + "\0" * 36,
        "truncated: 9000000 points need 108000000 bytes, the file holds 36",
    ),
    "compressed": (
        compressed_claiming(4_000_000_000),
        "its data unpacks to 4000000000 bytes, 3 points are 36",
    ),
    "huge": (
        PCD.replace("WIDTH 3", "WIDTH 30000000").replace("POINTS 3", "POINTS 30000000"),
        "30000000 points is more than the 20000000 Eva reads",
    ),
}


@pytest.mark.parametrize("name", BAD_PCDS)
def test_a_bad_pcd_header_is_one_line_in_words_naming_the_file(tmp_path, capsys, name):
    text, why = BAD_PCDS[name]
    path = tmp_path / f"{name}.pcd"
    path.write_bytes(text if isinstance(text, bytes) else text.encode("latin-1"))
    code, out, err = eva(capsys, "objects", "segment", path)
    assert code == 2
    assert err.startswith(f"eva: {path}: not a PCD point cloud: {why}")
    assert len(err.splitlines()) == 1 and "pydantic" not in err and "Traceback" not in err


def test_a_pcd_camera_names_a_bad_cloud_and_plays_the_next(tmp_path):
    from app.tabletop import load_depth_frame
    from hardware.pcd_camera import PcdCamera
    from hardware.protocols import DeviceError

    (tmp_path / "1.pcd").write_text(PCD + POINTS)
    (tmp_path / "2.pcd").write_text(PCD.replace("SIZE 4 4 4", "SIZE 4 4") + POINTS)
    (tmp_path / "3.pcd").write_text(PCD + POINTS)
    camera = PcdCamera(tmp_path, load_depth_frame, loop=False)
    camera.open()
    assert camera.read().points.shape == (1, 3, 3)  # the 3x1 grid
    with pytest.raises(DeviceError) as refused:
        camera.read()
    assert f"{tmp_path / '2.pcd'}: not a PCD point cloud: the FIELDS line names 3" in str(
        refused.value
    )
    assert camera.read().points.shape == (1, 3, 3)  # the 3x1 grid


def test_an_empty_cloud_is_read_and_then_said_to_hold_nothing(tmp_path, capsys):
    path = tmp_path / "none.pcd"
    path.write_text(PCD.replace("WIDTH 3", "WIDTH 0").replace("POINTS 3", "POINTS 0"))
    code, _, err = eva(capsys, "objects", "segment", path)
    assert (code, err) == (2, f"eva: {path}: the cloud has no measured points (none, or all NaN)\n")


def test_people_add_finds_the_face_of_a_large_photo_in_a_fraction_of_its_memory(tmp_path):
    """A 6000x6000 photo (36 megapixels, within the limit) used to take about 1.8 GB in the
    face detector; it is scaled to 1600 pixels a side first, and its face still found."""
    from hardware.sim.scenarios import astronaut_face

    face = astronaut_face()
    face = cv2.cvtColor(face, cv2.COLOR_BGR2GRAY) if face.ndim == 3 else face
    photo = np.full((6000, 6000), 128, np.uint8)
    photo[2000 : 2000 + 1800, 2500 : 2500 + 1800] = cv2.resize(face, (1800, 1800))
    photos, data = tmp_path / "photos", tmp_path / "data"
    photos.mkdir()
    cv2.imwrite(str(photos / "big.png"), photo)
    code, _, err, peak_mb = eva_process(
        "people", "add", "Anna", "--from-dir", photos, "--data-dir", data
    )
    assert code == 0, err
    assert [name for name, _ in database(data)] == ["Anna"]
    assert peak_mb < 900, peak_mb  # the grey photo alone is 36 MB, its colour decode 108 MB


def test_a_ply_shorter_than_its_header_says_is_named_truncated(tmp_path, capsys):
    """trimesh keeps the vertices that are there; a cut file is said, not half-read."""
    header = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
    body = "property float z\nend_header\n0 0 1\n0 1 1\n1 0 1\n"
    cut = tmp_path / "cut.ply"
    cut.write_text(header + body)
    code, out, err = eva(capsys, "objects", "esf", cut)
    assert code == 2
    assert err == f"eva: {cut}: truncated: its header promises 5 vertices, the file holds 3\n"
    whole = tmp_path / "whole.ply"
    whole.write_text(header.replace("vertex 5", "vertex 3") + body)
    assert eva(capsys, "objects", "esf", whole)[0] == 0


def test_a_ply_whose_vertex_count_is_no_count_is_refused(tmp_path, capsys):
    """`element vertex -3`: trimesh read on, and a result was computed on what followed."""
    header = "ply\nformat ascii 1.0\nelement vertex -3\nproperty float x\nproperty float y\n"
    body = "property float z\nend_header\n" + "0 0 1\n0 1 1\n1 0 1\n" * 100
    path = tmp_path / "minus.ply"
    path.write_text(header + body)
    code, _, err = eva(capsys, "objects", "esf", path)
    assert (code, err) == (2, f"eva: {path}: its header's vertex count '-3' is no count\n")


def test_a_pcd_with_more_points_than_its_header_is_not_called_truncated(tmp_path, capsys):
    path = tmp_path / "long.pcd"
    path.write_text(PCD + POINTS * 5)  # 15 points for a 3x1 grid
    code, _, err = eva(capsys, "objects", "segment", path)
    assert code == 2
    assert "holds more than its header says: 15 points for a 3x1 grid" in err
