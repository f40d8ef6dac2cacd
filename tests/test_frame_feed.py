"""Frames from the capture loop to the activity: newest-only live, one by one in lockstep."""

import threading

import numpy as np

from hardware.frame_feed import FrameFeed
from hardware.protocols import Frame

IMAGE = np.zeros((2, 2, 3), np.uint8)


def frame(i):
    return Frame(t=i / 30, image=IMAGE, index=i)


def test_live_consumer_gets_newest_and_counts_dropped():
    feed = FrameFeed(lockstep=False)
    sub = feed.subscribe()
    cancelled = threading.Event()
    for i in range(5):
        feed.publish(frame(i))  # never blocks
    assert sub.next(cancelled).index == 4
    feed.publish(frame(7))
    assert sub.next(cancelled).index == 7
    assert sub.dropped == 2


def test_lockstep_consumer_sees_every_frame_in_order():
    feed = FrameFeed(lockstep=True)
    sub = feed.subscribe()
    seen = []
    cancelled = threading.Event()

    def consume():
        while (f := sub.next(cancelled)) is not None:
            seen.append(f.index)

    worker = threading.Thread(target=consume)
    worker.start()
    for i in range(50):
        feed.publish(frame(i))
        # publish returned: the consumer has finished frame i and nothing later.
        assert seen[-1] == i
    cancelled.set()
    worker.join(timeout=2)
    assert seen == list(range(50))
    assert sub.dropped == 0


def test_cancel_wakes_a_waiting_consumer():
    feed = FrameFeed(lockstep=True)
    sub = feed.subscribe()
    cancelled = threading.Event()
    result = []
    worker = threading.Thread(target=lambda: result.append(sub.next(cancelled)))
    worker.start()
    cancelled.set()
    worker.join(timeout=1)
    assert not worker.is_alive() and result == [None]


def test_publish_does_not_wait_without_a_consumer():
    feed = FrameFeed(lockstep=True)
    sub = feed.subscribe()
    sub.close()
    for i in range(3):
        feed.publish(frame(i))
    assert feed.latest.index == 2
