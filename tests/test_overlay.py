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
