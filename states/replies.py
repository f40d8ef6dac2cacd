"""What Eva says to each command, in English or German, and where it goes after saying it."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from types import MappingProxyType

from hardware.protocols import HeadPose
from speech.utterance import Intent

# Said for anything not understood, and for a recognition too unsure to act on.
NOT_UNDERSTOOD = "Sorry, please say that again."

# The intents that answer a question, and what else may be said while Eva waits for one.
CONFIRMATIONS = frozenset({"yes", "no"})
CONFIRM_ALSO = frozenset({"stop", "goodbye", "again"})


def allowed_intents(intents: Iterable[str], asking: bool) -> frozenset[str]:
    """The intents that make sense now: answers only while a question is open."""
    if asking:
        return frozenset(i for i in intents if i in CONFIRMATIONS | CONFIRM_ALSO)
    return frozenset(i for i in intents if i not in CONFIRMATIONS)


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
            "lost_you": "I have lost you.",
            "lost_named": "I have lost {name}.",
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
            "ask_name": "Please tell me your name: say learn person and your name.",
            "bad_name": "I cannot take that name: {error}.",
            "face_unclear": "I could not see your face well, {person}.",
            "met": "Nice to meet you, {person}.",
            "know_better": "Thank you, {person}, I know you better now.",
            "relearn_ask": "I already know {person}. Shall I learn more of {person}'s face? "
            "Please say yes or no.",
            "relearn_no": "OK, I learn nothing more of {person}.",
            "say_yes_or_no": "Please say yes or no.",
            "you_are": "You are {name}.",
            "unknown_person": "I don't know you yet.",
            "no_face": "I can't see a face.",
            "this_is": "This is a {object}, I am {percent} % sure.",
            "no_object": "I can't find an object in front of me.",
            "still_learning_objects": "I am still learning the objects, ask me again in a moment.",
            "here_is": "Here is the {object}.",
            "not_found": "I could not find a {object}.",
            "device_problem": "I have a problem with my {device}. I stopped.",
            "went_wrong": "Something went wrong. I stopped.",
        },
        "de": {
            "not_understood": "Entschuldigung, bitte sag das noch einmal.",
            "hello": "Hallo, ich bin Eva.",
            "how_are_you": "Mir geht es gut, danke.",
            "follow": "OK, ich folge dir.",
            "follow_named": "OK, ich folge {name}.",
            "lost_you": "Ich habe dich verloren.",
            "lost_named": "Ich habe {name} verloren.",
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
            "ask_name": "Bitte sag mir deinen Namen: sag lerne Person und deinen Namen.",
            "bad_name": "Diesen Namen kann ich nicht nehmen: {error}.",
            "face_unclear": "Ich konnte dein Gesicht nicht gut sehen, {person}.",
            "met": "Schön, dich kennenzulernen, {person}.",
            "know_better": "Danke, {person}, jetzt kenne ich dich besser.",
            "relearn_ask": "Ich kenne {person} schon. Soll ich mehr von {person} lernen? "
            "Bitte sag ja oder nein.",
            "relearn_no": "OK, ich lerne nichts mehr von {person}.",
            "say_yes_or_no": "Bitte sag ja oder nein.",
            "you_are": "Du bist {name}.",
            "unknown_person": "Ich kenne dich noch nicht.",
            "no_face": "Ich sehe kein Gesicht.",
            "this_is": "Das ist {object_nom}, ich bin mir zu {percent} % sicher.",
            "no_object": "Ich finde kein Objekt vor mir.",
            "still_learning_objects": "Ich lerne die Objekte noch, frag mich gleich noch einmal.",
            "here_is": "Hier ist {object_nom}.",
            "not_found": "Ich konnte {object} nicht finden.",
            "device_problem": "Ich habe ein Problem: {device}. Ich habe aufgehört.",
            "went_wrong": "Etwas ist schiefgegangen. Ich habe aufgehört.",
        },
    }
)

# German words for the canonical slot values the English replies say as they are; objects
# with their article (nominative), as "das ist die Tasse" and "ich suche den Hammer" need.
_GERMAN_WORDS = {
    "left": "links",
    "right": "rechts",
    "up": "oben",
    "down": "unten",
    "ahead": "vorne",
}
_GERMAN_OBJECTS = {
    "mug": "die Tasse",
    "cup": "die Tasse",
    "banana": "die Banane",
    "apple": "der Apfel",
    "bowl": "die Schüssel",
    "hammer": "der Hammer",
    "car": "das Auto",
    "airplane": "das Flugzeug",
    "horse": "das Pferd",
    "bottle": "die Flasche",
    "microphone": "das Mikrofon",
    "box": "die Schachtel",
    "ball": "der Ball",
    "knife": "das Messer",
    "spoon": "der Löffel",
    "vase": "die Vase",
    "lamp": "die Lampe",
    "chair": "der Stuhl",
    "guitar": "die Gitarre",
    "pliers": "die Zange",
}


def say(language: str, key: str, **slots: object) -> str:
    """The sentence `key` in `language`, its `{...}` filled from `slots` (as said there)."""
    if language not in SENTENCES:
        raise ValueError(
            f"no replies in language {language!r}; choose one of {', '.join(SENTENCES)}"
        )
    words = {key: str(value) for key, value in slots.items()}
    if language == "de":
        words = {key: _GERMAN_WORDS.get(value, value) for key, value in words.items()}
        if "object" in words:
            nominative = _GERMAN_OBJECTS.get(words["object"], words["object"])
            words["object_nom"] = nominative
            words["object"] = nominative.replace("der ", "den ", 1)  # accusative
    return SENTENCES[language][key].format(**words)


def reply_for(
    intent: Intent | None,
    busy: bool,
    language: str = "en",
    last_reply: str | None = None,
    knows: Callable[[str], bool] = lambda name: False,
) -> tuple[str, str]:
    """(sentence to say, next state id) for a command; `busy` if an activity was running.

    `last_reply` is what Eva said before, for "again"; `knows(name)` whether someone of
    that name is enrolled (learning them again asks first). Next state ids beyond the
    chart's main, follow_face and end: learn_person, classify_object, who_am_i,
    find_object, confirm.
    """
    slots = dict(intent.slots) if intent is not None else {}

    def answer(key: str, state: str = "main") -> tuple[str, str]:
        return say(language, key, **slots), state

    name = intent.name if intent is not None else None
    if name in ("hello", "how_are_you", "sleep", "good_job", "who_am_i"):
        return answer(name, "who_am_i" if name == "who_am_i" else "main")
    if name == "follow":
        # The name slot holds only enrolled people, so a name here is someone Eva knows.
        return answer("follow_named" if "name" in slots else "follow", "follow_face")
    if name == "stop":
        return answer("stopped" if busy else "idle")
    if name == "look":
        slots.setdefault("direction", "ahead")
        return answer("look")
    if name == "goodbye":
        return answer("goodbye", "end")
    if name == "learn_person":
        if "person" not in slots:
            return answer("learn", "learn_person")
        if knows(slots["person"]):
            return answer("relearn_ask", "confirm")
        return answer("learn_named", "learn_person")
    if name == "classify_object":
        return answer("classify_object", "classify_object")
    if name == "find":
        return answer("find", "find_object")
    if name == "again":
        return (last_reply, "main") if last_reply else answer("nothing_said")
    return answer("not_understood")


def confirmation_reply(
    intent: Intent | None, person: str, language: str = "en", last_reply: str | None = None
) -> tuple[str, str]:
    """(sentence, next state) while Eva waits for yes or no to learning `person` again."""
    name = intent.name if intent is not None else None
    if name == "yes":
        return say(language, "learn_named", person=person), "learn_person"
    if name == "no":
        return say(language, "relearn_no", person=person), "main"
    if name == "again" and last_reply:
        return last_reply, "confirm"
    if name in CONFIRM_ALSO:
        return reply_for(intent, True, language, last_reply)  # stop: no longer waiting
    return say(language, "say_yes_or_no"), "confirm"


def lost_sentence(language: str, name: str | None) -> str:
    """What Eva says when the person it followed is gone (named when it knew them)."""
    return say(language, "lost_named", name=name) if name else say(language, "lost_you")


def failure_reply(error: Exception | None, language: str = "en") -> str:
    device = getattr(error, "device", None)
    if device:
        return say(language, "device_problem", device=device)
    return say(language, "went_wrong")
