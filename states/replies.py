"""What Eva says to each command, in English or German, and where it goes after saying it."""

from __future__ import annotations

from types import MappingProxyType

from hardware.protocols import HeadPose
from speech.utterance import Intent

# Said for anything not understood, and for a recognition too unsure to act on.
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

# Sentences by key, per language; `{...}` are filled from the intent's slots.
SENTENCES = MappingProxyType(
    {
        "en": {
            "not_understood": NOT_UNDERSTOOD,
            "hello": "Hello, I am Eva.",
            "how_are_you": "I am fine, thank you.",
            "follow": "OK, I will follow you.",
            "follow_named": "OK, I will follow {name}.",
            "stopped": "OK, I stopped.",
            "idle": "I am not doing anything.",
            "look": "Looking {direction}.",
            "sleep": "Good night.",
            "goodbye": "Goodbye!",
            "learn_named": "Please look at me, {person}.",
            "learn": "Please look at me while I learn your face.",
            "who_am_i": "Let me have a look at you.",
            "classify_object": "Let me have a look at it.",
            "find": "I will look for the {object}.",
            "good_job": "Thank you!",
            "nothing_said": "I have not said anything yet.",
        },
        "de": {
            "not_understood": "Entschuldigung, bitte sag das noch einmal.",
            "hello": "Hallo, ich bin Eva.",
            "how_are_you": "Mir geht es gut, danke.",
            "follow": "OK, ich folge dir.",
            "follow_named": "OK, ich folge {name}.",
            "stopped": "OK, ich habe aufgehört.",
            "idle": "Ich mache gerade nichts.",
            "look": "Ich schaue nach {direction}.",
            "sleep": "Gute Nacht.",
            "goodbye": "Tschüss!",
            "learn_named": "Bitte schau mich an, {person}.",
            "learn": "Bitte schau mich an, während ich dein Gesicht lerne.",
            "who_am_i": "Lass mich dich ansehen.",
            "classify_object": "Lass mich das ansehen.",
            "find": "Ich suche {object}.",
            "good_job": "Danke!",
            "nothing_said": "Ich habe noch nichts gesagt.",
        },
    }
)

# German words for the canonical slot values the English replies say as they are.
_GERMAN_WORDS = {
    "left": "links",
    "right": "rechts",
    "up": "oben",
    "down": "unten",
    "ahead": "vorne",
    "mug": "die Tasse",
    "banana": "die Banane",
    "apple": "den Apfel",
    "bowl": "die Schüssel",
    "hammer": "den Hammer",
    "car": "das Auto",
    "airplane": "das Flugzeug",
    "horse": "das Pferd",
    "bottle": "die Flasche",
    "microphone": "das Mikrofon",
    "cup": "die Tasse",
}


def reply_for(
    intent: Intent | None, busy: bool, language: str = "en", last_reply: str | None = None
) -> tuple[str, str]:
    """(sentence to say, next state id) for a command; `busy` if an activity was running.

    `last_reply` is what Eva said before, for "again". Next state ids beyond the chart's
    main, follow_face and end: learn_person, classify_object, who_am_i, find_object.
    """
    if language not in SENTENCES:
        raise ValueError(
            f"no replies in language {language!r}; choose one of {', '.join(SENTENCES)}"
        )
    words = SENTENCES[language]
    slots = dict(intent.slots) if intent is not None else {}
    if language == "de":
        slots = {key: _GERMAN_WORDS.get(value, value) for key, value in slots.items()}

    def say(key: str, state: str = "main") -> tuple[str, str]:
        return words[key].format(**slots), state

    name = intent.name if intent is not None else None
    if name in ("hello", "how_are_you", "sleep", "good_job", "who_am_i"):
        return say(name, "who_am_i" if name == "who_am_i" else "main")
    if name == "follow":
        # The name slot holds only enrolled people, so a name here is someone Eva knows.
        return say("follow_named" if "name" in slots else "follow", "follow_face")
    if name == "stop":
        return say("stopped" if busy else "idle")
    if name == "look":
        slots.setdefault("direction", "ahead" if language == "en" else "vorne")
        return say("look")
    if name == "goodbye":
        return say("goodbye", "end")
    if name == "learn_person":
        return say("learn_named" if "person" in slots else "learn", "learn_person")
    if name == "classify_object":
        return say("classify_object", "classify_object")
    if name == "find":
        return say("find", "find_object")
    if name == "again":
        return (last_reply, "main") if last_reply else say("nothing_said")
    return say("not_understood")


def failure_reply(error: Exception | None) -> str:
    device = getattr(error, "device", None)
    if device:
        return f"I have a problem with my {device}. I stopped."
    return "Something went wrong. I stopped."
