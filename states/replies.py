"""What Eva says to each command, and where it goes after saying it."""

from __future__ import annotations

from hardware.protocols import HeadPose
from speech.utterance import Intent

NOT_UNDERSTOOD = "Sorry, I did not understand that."

# Poses for "look <direction>" and "sleep": far enough to be a clear gesture, within
# the reach of every supported head.
LOOK_POSES = {
    "left": HeadPose(45.0, 0.0),
    "right": HeadPose(-45.0, 0.0),
    "up": HeadPose(0.0, 20.0),
    "down": HeadPose(0.0, -20.0),
    "ahead": HeadPose(0.0, 0.0),
    "sleep": HeadPose(0.0, -25.0),
}


def reply_for(intent: Intent | None, busy: bool) -> tuple[str, str]:
    """(sentence to say, next state id) for a command; `busy` if an activity was running."""
    if intent is None:
        return NOT_UNDERSTOOD, "main"
    name = intent.name
    if name == "hello":
        return "Hello, I am Eva.", "main"
    if name == "how_are_you":
        return "I am fine, thank you.", "main"
    if name == "follow":
        if "name" in intent.slots:
            return f"I don't know {intent.slots['name']} yet.", "main"
        return "OK, I will follow you.", "follow_face"
    if name == "stop":
        return ("OK, I stopped." if busy else "I am not doing anything."), "main"
    if name == "look":
        return f"Looking {intent.slots.get('direction', 'ahead')}.", "main"
    if name == "sleep":
        return "Good night.", "main"
    if name == "goodbye":
        return "Goodbye!", "end"
    return NOT_UNDERSTOOD, "main"


def failure_reply(error: Exception | None) -> str:
    device = getattr(error, "device", None)
    if device:
        return f"I have a problem with my {device}. I stopped."
    return "Something went wrong. I stopped."
