"""Eigen/Fisher/LBPH recognisers: AT&T accuracy, open set, one person, bad input."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.face_crops import FaceCropper
from perception.recognizer import NO_FACE, UNKNOWN, FaceRecognizer

ATT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "faces" / "att"
pytestmark = pytest.mark.skipif(not ATT.is_dir(), reason=f"AT&T faces not found at {ATT}")


@pytest.fixture(scope="module")
def att():
    """12 people: images 1-5 to enroll, 6-10 to test; people 11-12 are strangers."""
    cropper = FaceCropper(align=False)
    data = {}
    for s in range(1, 13):
        data[f"s{s}"] = [
            cropper.normalise(cv2.imread(str(ATT / f"s{s}" / f"{i}.pgm"), 0)) for i in range(1, 11)
        ]
    return data


def split(att, people):
    train = [(img, n) for n in people for img in att[n][:5]]
    test = [(img, n) for n in people for img in att[n][5:]]
    return [i for i, _ in train], [n for _, n in train], [i for i, _ in test], [n for _, n in test]


@pytest.mark.parametrize("method", ["eigen", "fisher", "lbph"])
def test_each_method_recognises_enrolled_people(att, method):
    X, y, Xt, yt = split(att, [f"s{s}" for s in range(1, 11)])
    model = FaceRecognizer(method).fit(X, y)
    assert np.mean(model.predict_closed(Xt) == np.array(yt)) >= 0.9


def test_strangers_are_mostly_unknown_and_known_faces_mostly_named(att):
    X, y, Xt, yt = split(att, [f"s{s}" for s in range(1, 11)])
    model = FaceRecognizer("lbph").fit(X, y)
    strangers = att["s11"] + att["s12"]
    assert np.mean(model.predict(strangers) == UNKNOWN) >= 0.8
    assert np.mean(model.predict(Xt) == np.array(yt)) >= 0.8


def test_fisher_with_one_person_falls_back_and_says_so(att, caplog):
    X, y, Xt, _ = split(att, ["s1"])
    model = FaceRecognizer("fisher").fit(X, y)
    assert model.method_ == "eigen" and "two people" in caplog.text
    assert np.mean(model.predict(Xt) == "s1") >= 0.6
    assert np.mean(model.predict(att["s7"]) == UNKNOWN) >= 0.6


def test_a_crop_without_a_face_is_no_face(att):
    X, y, _, _ = split(att, ["s1", "s2"])
    model = FaceRecognizer("lbph", check_face=True).fit(X, y)
    wall = np.full((100, 100), 128, np.uint8)
    cv2.line(wall, (0, 50), (100, 50), 40, 3)
    assert model.predict([wall])[0] == NO_FACE
    assert model.predict([att["s1"][6]])[0] == "s1"


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="face method 'pca'"):
        FaceRecognizer("pca").fit([np.zeros((100, 100), np.uint8)], ["a"])
    with pytest.raises(ValueError, match="one size"):
        FaceRecognizer().fit([np.zeros((100, 100), np.uint8), np.zeros((90, 90), np.uint8)], "ab")
    with pytest.raises(ValueError, match="not trained"):
        FaceRecognizer().predict([np.zeros((100, 100), np.uint8)])
