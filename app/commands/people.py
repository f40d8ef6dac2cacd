"""`eva people list|add|remove|rename|export|import`: the face database from the command line."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli import Commands, add_common
from app.config import LimitsConfig, load_config
from app.paths import create_private, data_dir
from facedb import FaceDB, FaceDBError, validate_name

if TYPE_CHECKING:
    import numpy as np

    from facedb.store import StoredFace

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".pgm", ".bmp", ".tif", ".tiff"}
DETECT_SIDE = 1600  # longest side of a photo searched for a face


def register(cli: Commands) -> None:
    people = cli.top.add_parser("people", help="the people Eva knows")
    sub = people.add_subparsers(dest="people_command", required=True, metavar="ACTION")
    listing = sub.add_parser("list", help="list known people and their image counts")
    listing.add_argument("--json", action="store_true", help='print [{"name": ..., "images": n}]')
    listing.set_defaults(handler=_list)
    add = sub.add_parser("add", help="enroll a person from a folder of photos")
    add.add_argument("name")
    add.add_argument("--from-dir", required=True, metavar="DIR")
    add.add_argument("--cropped", action="store_true", help="the images are face crops already")
    add.add_argument(
        "--merge", action="store_true", help="NAME is known: add these images to that person"
    )
    add.set_defaults(handler=_add)
    remove = sub.add_parser("remove", help="forget a person")
    remove.add_argument("name")
    remove.set_defaults(handler=_remove)
    rename = sub.add_parser("rename", help="rename a person")
    rename.add_argument("old")
    rename.add_argument("new")
    rename.set_defaults(handler=_rename)
    export = sub.add_parser("export", help="write a person's face crops as PNG files")
    export.add_argument("name")
    export.add_argument("dir", help="the crops go into the new folder DIR/NAME")
    export.add_argument(
        "--force", action="store_true", help="DIR/NAME has files: replace it with the export"
    )
    export.set_defaults(handler=_export)
    imp = sub.add_parser("import", help="enroll every person of DIR (one folder of crops each)")
    imp.add_argument("dir")
    imp.set_defaults(handler=_import)
    for parser in (listing, add, remove, rename, export, imp):
        add_common(parser)


def _db(args: argparse.Namespace) -> FaceDB:
    return FaceDB(data_dir(args.data_dir))


def _list(args: argparse.Namespace) -> int:
    with _db(args) as db:
        people = db.people()
    if args.json:
        print(
            json.dumps([{"name": p.name, "images": p.images} for p in people], ensure_ascii=False)
        )
    else:
        for p in people:
            print(f"{p.name}\t{p.images}")
    return 0


MIN_CROP_PX = 8  # a ready-cut face smaller than this a side holds no face to learn


def faces_from_dir(
    folder: str | Path,
    cropped: bool,
    faceless: list[Path] | None = None,
    max_pixels: int = LimitsConfig.max_image_pixels,
) -> list[StoredFace]:
    """Face crops from the images of `folder`; one clear error for an unusable folder or file
    (one of more than `max_pixels` too, found from its header before it is decoded).

    Images in which no face is found are left out and, if given, listed in `faceless`.
    """
    import cv2

    from facedb.store import StoredFace
    from hardware.image_files import ImageFileError, read_image
    from perception.face_crops import FaceCropper
    from perception.face_detector import FaceDetector

    folder = Path(folder)
    if not folder.is_dir():
        raise FaceDBError(f"{folder}: not a folder")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise FaceDBError(f"{folder}: no image files ({', '.join(sorted(IMAGE_SUFFIXES))})")
    cropper, detector = FaceCropper(), FaceDetector(min_size=24, full_frame_scale=1.0)
    faces = []
    for path in files:
        try:
            gray = read_image(path, cv2.IMREAD_GRAYSCALE, max_pixels)
        except ImageFileError as err:  # one bad file refuses the folder: nobody half-enrolled
            raise FaceDBError(str(err)) from None
        if cropped:
            if min(gray.shape) < MIN_CROP_PX:  # one bad file refuses the folder, as above
                h, w = gray.shape
                raise FaceDBError(f"{path}: a {w}x{h} image is too small to be a face crop")
            faces.append(StoredFace(cropper.normalise(gray), source=str(path)))
            continue
        gray = _detection_size(gray)
        found = detector.detect(gray)
        if found:
            box = max(found, key=lambda d: d.box.area).box
            crop = cropper.crop(gray, box)
            faces.append(StoredFace(crop.image, source=str(path), quality=crop.sharpness))
        elif faceless is not None:
            faceless.append(path)
    if not faces:
        raise FaceDBError(
            f"{folder}: no face found in any of its {len(files)} images "
            "(if they are face crops already, add --cropped)"
        )
    return faces


def _detection_size(gray: np.ndarray) -> np.ndarray:
    """A photo scaled down to at most DETECT_SIDE pixels a side: the face detector needs
    about 50 bytes a pixel, so a 36-megapixel photo would take 1.8 GB, and a face crop
    (100 x 100) needs no more."""
    import cv2

    scale = DETECT_SIDE / max(gray.shape)
    if scale >= 1:
        return gray
    return cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)


def _add(args: argparse.Namespace) -> int:
    faceless: list[Path] = []
    limit = load_config(args.config).limits.max_image_pixels
    faces = faces_from_dir(args.from_dir, args.cropped, faceless, limit)
    with _db(args) as db:
        known = db.find(args.name)
        if known is not None and not args.merge:
            raise FaceDBError(
                f"person {known!r} is already known; add --merge to give them these images"
            )
        info = db.add(args.name, faces, merge=args.merge)
    print(f"added {len(faces)} images to {info.name}, who has {info.images} now")
    if faceless:
        names = ", ".join(p.name for p in faceless)
        print(
            f"left out {len(faceless)} images with no face found: {names} "
            "(if the images are face crops already, add --cropped)",
            file=sys.stderr,
        )
    return 0


def _remove(args: argparse.Namespace) -> int:
    with _db(args) as db:
        name = db.find(args.name) or args.name
        db.remove(args.name)
    print(f"removed {name}")
    return 0


def _rename(args: argparse.Namespace) -> int:
    with _db(args) as db:
        db.rename(args.old, args.new)
    print(f"renamed {args.old} to {args.new}")
    return 0


def _export(args: argparse.Namespace) -> int:
    with _db(args) as db:
        name = db.find(args.name) or args.name
        images, _ = db.faces(args.name)
    pngs = [_png_bytes(image, name, i) for i, image in enumerate(images)]
    root = Path(args.dir)
    out = root / name
    if out.is_symlink():
        raise FaceDBError(f"{out}: is a symbolic link; not exporting through it")
    if out.exists() and not out.is_dir():
        raise FaceDBError(f"{out}: exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not args.force:
        raise FaceDBError(f"{out}: not empty; add --force to replace it with the export")
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{name}.export-", dir=root))  # 0700
    except OSError as err:
        raise FaceDBError(f"{root}: cannot create a folder in it ({err.strerror})") from None
    try:
        for i, png in enumerate(pngs):
            _write_new(staging / f"{i:04d}.png", png, out)
        _swap_in(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    print(f"wrote {len(images)} images of {name} to {out}")
    return 0


def _png_bytes(image, name: str, i: int) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise FaceDBError(f"image {i} of {name}: could not be coded as PNG")
    return buf.tobytes()


def _write_new(path: Path, data: bytes, out: Path) -> None:
    """Create `path` (0600; never an existing file or through a link) and write all of
    `data` to disk, or raise naming it: cv2.imwrite only warns when a write fails."""
    try:
        with create_private(path) as file:  # a buffered write() writes all of it or raises
            file.write(data)
            file.flush()
            os.fsync(file.fileno())  # on disk before the swap drops the old export
    except OSError as err:
        raise FaceDBError(
            f"{out / path.name}: cannot write ({err.strerror}); nothing exported, "
            f"{out} left as it was"
        ) from None


def _swap_in(staging: Path, out: Path) -> None:
    """Put the finished `staging` folder at `out` by renames, the old `out` only dropped
    once the new one is in place: no moment shows a mixture, a failure keeps the old one."""
    try:
        if not out.exists():
            os.rename(staging, out)
            return
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.rename(out, old)  # onto an empty folder: allowed, and a link is moved, not followed
        try:
            os.rename(staging, out)
        except OSError:
            os.rename(old, out)
            raise
    except OSError as err:
        raise FaceDBError(f"{out}: cannot put the export in place ({err.strerror})") from None
    shutil.rmtree(old)  # rmtree does not follow links


def _import(args: argparse.Namespace) -> int:
    """Every folder of DIR, one person each, in one transaction: all of them or nobody."""
    root = Path(args.dir)
    if not root.is_dir():
        raise FaceDBError(f"{root}: not a folder")
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    if not folders:
        raise FaceDBError(f"{root}: no person folders in it")
    try:
        names = [_folder_name(f) for f in folders]
        limit = load_config(args.config).limits.max_image_pixels
        people = [
            (name, faces_from_dir(f, cropped=True, max_pixels=limit))
            for name, f in zip(names, folders, strict=True)
        ]
    except FaceDBError as err:
        raise FaceDBError(f"{err}; nothing imported") from None
    with _db(args) as db:
        try:
            added = db.add_many(people)
        except FaceDBError as err:
            raise FaceDBError(f"{root}: {err}; nothing imported") from None
    for info in added:
        print(f"imported {info.name}: {info.images} images")
    return 0


def _folder_name(folder: Path) -> str:
    try:
        return validate_name(folder.name)
    except FaceDBError as err:
        raise FaceDBError(f"{folder}: {err}") from None
