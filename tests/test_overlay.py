"""The overlay's text: white letters in a dark outline that stays on the letters."""

import cv2
import numpy as np

from app.overlay import annotate


def test_outline_hugs_the_letters_and_the_letters_sit_where_drawn():
    grey = np.full((80, 400, 3), 128, np.uint8)
    out = annotate(grey, "follow_face", "", 12.5, None)[:30]
    letters = np.all(out > 200, axis=2)
    outline = np.all(out < 60, axis=2)
    plain = np.full((80, 400, 3), 128, np.uint8)
    text = f"t={12.5:6.2f}s  state: follow_face"
    cv2.putText(plain, text, (10, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255,) * 3, 1, cv2.LINE_AA)
    alone = np.all(plain[:30] > 200, axis=2)
    # the letters where thin text draws them (their soft edges go into the outline)
    assert not (letters & ~alone).any() and letters.sum() >= 0.5 * alone.sum()
    columns = lambda mask: np.nonzero(mask.any(axis=0))[0][[0, -1]]  # noqa: E731
    assert np.all(np.abs(columns(outline) - columns(letters)) <= 2)  # no drift to the right
    near = cv2.dilate(outline.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert near[letters].all()  # every letter pixel has the dark outline next to it


def test_the_answer_is_tinted_and_labelled_a_scans_look_only_outlined():
    from app.overlay import AMBER, Sighting

    grey = np.full((480, 640, 3), 100, np.uint8)
    outline = np.array([(300, 250), (360, 250), (360, 330), (300, 330)], float)
    final = annotate(grey, "classify_object", "", 1.0, None, Sighting(outline, "mug 94 %", True))
    look = annotate(grey, "classify_object", "", 1.0, None, Sighting(outline, "bowl 40 %", False))
    inside = (slice(260, 320), slice(310, 350))
    tint = final[inside].astype(int) - grey[inside]
    # tinted toward amber (BGR: more red and green than blue), the scan's look left plain
    assert tint[..., 2].mean() > 30 and tint[..., 1].mean() > 20 and tint[..., 0].mean() < 0
    assert np.array_equal(look[inside], grey[inside])
    edge = final[250, 330].astype(int)
    assert np.abs(edge - AMBER).max() < 60  # the outline itself in amber
    assert not np.array_equal(look[250, 330], grey[250, 330])  # the look's thin outline
    label = final[200:250, 295:460]
    assert (np.all(label > 200, axis=2)).sum() > 50  # white letters above the object


def test_a_person_followed_by_their_body_is_boxed_in_amber_and_named_person():
    from app.overlay import AMBER, RED
    from hardware.protocols import HeadPose
    from perception.geometry import Box
    from states.follow_face import FollowStep

    grey = np.full((480, 640, 3), 100, np.uint8)
    body = Box(280.0, 200.0, 360.0, 280.0)
    step = FollowStep(0, 0.0, HeadPose(0, 0), (), None, None, False, person_id=3, body=body)
    out = annotate(grey, "follow_face", "", 1.0, step)
    assert np.abs(out[200, 320].astype(int) - AMBER).max() < 40  # the box's top edge
    assert np.abs(out[240, 280].astype(int) - AMBER).max() < 40  # its left edge
    assert np.array_equal(out[225, 300], grey[225, 300])  # no face box, no cross inside
    assert not np.any(np.all(out == RED, axis=2))
    assert (np.all(out[160:200, 280:380] > 200, axis=2)).sum() > 30  # "person" above it


def test_text_that_is_no_ascii_or_no_character_is_drawn_in_a_child_without_a_crash():
    """cv2.putText on a lone surrogate killed the process (a segmentation fault): a
    command posted as JSON's "\\udfff follow me" was drawn as heard on every frame."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from app.overlay import _text\n"
        "image = np.zeros((60, 400, 3), np.uint8)\n"
        "_text(image, 'heard: \\udfff f\\u00fcr mich \\u263a', (5, 40))\n"
        "print(int(image.max()))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) == 255  # the letters were drawn


def test_a_video_goes_in_its_place_at_close_and_one_with_no_frame_leaves_the_old_one(tmp_path):
    """Stopped before its first frame (Ctrl-C at start), a session left an unreadable
    257-byte file where the last run's video was."""
    from app.overlay import VideoSink

    path = tmp_path / "demo.mp4"
    path.write_bytes(b"the last run's video")
    VideoSink(str(path), 30.0, (64, 48)).close()
    assert path.read_bytes() == b"the last run's video"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo.mp4"]
    video = VideoSink(str(path), 30.0, (64, 48))
    for i in range(5):
        video.write(np.full((48, 64, 3), 40 * i, np.uint8))
    assert path.read_bytes() == b"the last run's video"  # until it is whole
    video.close()
    capture = cv2.VideoCapture(str(path))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 5
    capture.release()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo.mp4"]


def test_a_folder_at_the_videos_path_is_refused_before_any_frame(tmp_path):
    """With the frames going to a .part file beside it, the folder was found only at the
    move into its place, after the whole session, as a traceback."""
    import pytest

    from app.overlay import VideoSink

    (tmp_path / "demo.mp4").mkdir()
    with pytest.raises(OSError, match="demo.mp4: it is a folder"):
        VideoSink(str(tmp_path / "demo.mp4"), 30.0, (64, 48))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo.mp4"]
