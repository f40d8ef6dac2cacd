"""Eigen/Fisher/LBPH recognisers: AT&T accuracy, open set, one person, bad input, LBP features,
shifted copies, per-method preprocessing, and `eva eval faces`' figures."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from app.commands.faces_eval import evaluate
from perception.face_crops import FaceCropper, Preprocessing, shifted
from perception.recognizer import (
    NO_FACE,
    PREPROCESSING,
    UNKNOWN,
    FaceRecognizer,
    LBPHistograms,
)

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


@pytest.mark.parametrize("method", ["eigen", "fisher"])
def test_learning_shifted_copies_recognises_faces_the_detector_boxed_off_centre(att, method):
    X, y, Xt, yt = split(att, [f"s{s}" for s in range(1, 11)])
    moved = list(np.concatenate(shifted(np.stack(Xt), 0.05)))
    truth = np.tile(yt, 8)
    plain = np.mean(FaceRecognizer(method, shift=0).fit(X, y).predict_closed(moved) == truth)
    model = FaceRecognizer(method).fit(X, y)
    assert model.shift_ > 0 and len(model.labels_) == 9 * len(X)
    assert np.mean(model.predict_closed(moved) == truth) >= plain + 0.05


def test_fisher_pca_stage_keeps_at_least_one_axis_fewer_than_the_people(att):
    X, y, Xt, yt = split(att, [f"s{s}" for s in range(1, 11)])
    model = FaceRecognizer("fisher", fisher_pca=2).fit(X, y)
    assert model.components_.shape == (16 * 16, 9)  # 10 people: 9 discriminants
    assert np.mean(model.predict_closed(Xt) == np.array(yt)) >= 0.9


def test_each_method_preprocesses_its_own_way_unless_told(att):
    X, y, Xt, yt = split(att, ["s1", "s2", "s3"])
    assert FaceRecognizer("eigen").fit(X, y).preprocessing_ == PREPROCESSING["eigen"]
    lit = Preprocessing(illumination="clahe", size=24)
    model = FaceRecognizer("eigen", preprocessing=lit).fit(X, y)
    assert model.preprocessing_ == lit and model.components_.shape[0] == 24 * 24
    assert np.mean(model.predict_closed(Xt) == np.array(yt)) >= 0.8


@pytest.mark.parametrize("method", ["eigen", "fisher", "lbph"])
def test_strangers_are_mostly_unknown_and_known_faces_mostly_named(att, method):
    # Fisherfaces' leave-one-person-out threshold let 85 % of these strangers in: the
    # subspace is fitted to pull the enrolled people apart, not strangers from them.
    X, y, Xt, yt = split(att, [f"s{s}" for s in range(1, 11)])
    model = FaceRecognizer(method).fit(X, y)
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
    with pytest.raises(ValueError, match="face shift 3.0"):
        FaceRecognizer("eigen", shift=3).fit([np.zeros((100, 100), np.uint8)], ["a"])
    with pytest.raises(ValueError, match="not trained"):
        FaceRecognizer().predict([np.zeros((100, 100), np.uint8)])


def _reference_code(image, i, j, radius=2):
    """The LBP code of pixel (i, j) by the textbook loop: bilinear samples on a circle."""
    img = np.pad(image.astype(np.float64), ((0, 1), (0, 1)))  # weight 0 past the edge
    code = 0
    for bit in range(8):
        x = round(radius * np.cos(2 * np.pi * bit / 8), 9)
        y = round(-radius * np.sin(2 * np.pi * bit / 8), 9)
        fx, fy = int(np.floor(x)), int(np.floor(y))
        tx, ty = x - fx, y - fy
        value = (
            (1 - tx) * (1 - ty) * img[i + fy, j + fx]
            + tx * (1 - ty) * img[i + fy, j + fx + 1]
            + (1 - tx) * ty * img[i + fy + 1, j + fx]
            + tx * ty * img[i + fy + 1, j + fx + 1]
        )
        code |= int(value - image[i, j] > 1e-3) << bit
    return code


def test_lbp_codes_match_the_textbook_loop():
    rng = np.random.default_rng(1)
    images = rng.integers(0, 256, (3, 20, 24), dtype=np.uint8)
    codes = LBPHistograms()._codes(images)
    for n in range(3):
        expected = [[_reference_code(images[n], i, j) for j in range(2, 22)] for i in range(2, 18)]
        assert (codes[n] == np.array(expected)).all()


@pytest.mark.parametrize("uniform", [False, True])
def test_mirror_columns_give_the_mirror_images_histograms(att, uniform):
    lbp = LBPHistograms(uniform=uniform)
    crops = np.stack(att["s3"][:4])
    features = lbp.transform(crops)
    assert np.allclose((features**2).sum(axis=1), lbp.grid**2)  # every cell sums to 1
    mirrored = lbp.transform(np.ascontiguousarray(crops[:, :, ::-1]))
    assert np.allclose(features[:, lbp.mirror_columns()], mirrored, atol=1e-6)
    assert not np.allclose(features, mirrored)


def test_a_mirrored_face_is_as_near_as_the_face(att):
    X, y, _, _ = split(att, ["s1", "s2", "s3"])
    model = FaceRecognizer("lbph").fit(X, y)
    face = att["s2"][7]
    same, flipped = model.identify([face, np.ascontiguousarray(face[:, ::-1])])
    assert same.name == flipped.name == "s2"
    assert same.distance == pytest.approx(flipped.distance, abs=1e-4)


def test_eval_reports_accuracy_open_set_and_single_face_time(att):
    people = {n: att[n] for n in list(att)[:8]}
    f = evaluate(people, "lbph", seeds=2, strangers=2)["figures"]
    assert f["accuracy"] >= 0.9 and f["open_set"]["tar"] >= 0.7 and f["open_set"]["far"] <= 0.3
    assert 0 < f["predict_ms"] < 1000 and f["train_s"] > 0
    with pytest.raises(ValueError, match="--strangers 7"):
        evaluate(people, "lbph", seeds=1, strangers=7)
