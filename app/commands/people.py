"""`eva people list|add|remove|rename|export|import`: the face database from the command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli import Commands, add_common
from app.paths import data_dir
from facedb import FaceDB, FaceDBError

if TYPE_CHECKING:
    from facedb.store import StoredFace

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".pgm", ".bmp", ".tif", ".tiff"}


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
    export.add_argument("dir")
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


def faces_from_dir(
    folder: str | Path, cropped: bool, faceless: list[Path] | None = None
) -> list[StoredFace]:
    """Face crops from the images of `folder`; one clear error for an unusable folder or file.

    Images in which no face is found are left out and, if given, listed in `faceless`.
    """
    import cv2

    from facedb.store import StoredFace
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
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            raise FaceDBError(f"{path}: not a readable image")
        if cropped:
            faces.append(StoredFace(cropper.normalise(gray), source=str(path)))
            continue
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


def _add(args: argparse.Namespace) -> int:
    faceless: list[Path] = []
    faces = faces_from_dir(args.from_dir, args.cropped, faceless)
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
    import cv2

    with _db(args) as db:
        name = db.find(args.name) or args.name
        images, _ = db.faces(args.name)
    out = Path(args.dir) / name
    out.mkdir(parents=True, exist_ok=True)
    for i, image in enumerate(images):
        cv2.imwrite(str(out / f"{i:04d}.png"), image)
    print(f"wrote {len(images)} images of {name} to {out}")
    return 0


def _import(args: argparse.Namespace) -> int:
    root = Path(args.dir)
    if not root.is_dir():
        raise FaceDBError(f"{root}: not a folder")
    folders = sorted(p for p in root.iterdir() if p.is_dir())
    if not folders:
        raise FaceDBError(f"{root}: no person folders in it")
    # Read and check everything first, so a bad folder adds nobody.
    people = [(f.name, faces_from_dir(f, cropped=True)) for f in folders]
    with _db(args) as db:
        taken = [db.find(name) for name, _ in people if db.find(name)]
        if taken:
            raise FaceDBError(f"{root}: already known, nothing imported: {', '.join(taken)}")
        for name, faces in people:
            info = db.add(name, faces)
            print(f"imported {info.name}: {info.images} images")
    return 0
