"""The command language: templates per intent turn recognised text into an Intent."""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType

from speech.grammar import Slot, Template, split_words
from speech.utterance import Intent

# Politeness and the robot's name around a command do not change what it means. Optional
# parts are tried present-first, so a bare "hey eva" still reaches a template that says it.
ENGLISH_AROUND = ("[ [hey] eva [please] | please [eva] ]", "[please]")
# With the wake word on, a spoken command counts only if it begins with the robot's name.
ENGLISH_WAKE = ("[hey] eva [please]", "[please]")


class CommandLanguage:
    """Intents, each with its templates, over shared slots. Immutable; see `with_slot_values`.

    `parse` matches a whole utterance only (plus a leading "eva", "hey eva" or "please" and a
    trailing "please"); when two intents could match, the earlier one in `templates` wins.
    """

    def __init__(
        self,
        templates: Mapping[str, Sequence[str]],
        slots: Mapping[str, Slot] | None = None,
        around: tuple[str, str] = ENGLISH_AROUND,
        wake: tuple[str, str] = ENGLISH_WAKE,
    ) -> None:
        """`around` are the optional words before and after every command (name, "please");
        `wake` replaces them in `waking()`, where the robot's name is no longer optional."""
        self._slots = dict(slots or {})
        self._wake = wake
        self._lead, self._trail = (Template.parse(part, ()) for part in around)
        self._templates: dict[str, tuple[Template, ...]] = {}
        for intent, sources in templates.items():
            # The JSGF output names its rules after intents, beside <command> and <slot_...>.
            if not intent.isidentifier() or intent == "command" or intent.startswith("slot_"):
                raise ValueError(
                    f"intent name {intent!r} must be an identifier, "
                    "and neither 'command' nor 'slot_...'"
                )
            if isinstance(sources, str) or not sources:
                raise ValueError(f"intent {intent!r} needs a non-empty list of templates")
            self._templates[intent] = tuple(Template.parse(s, self._slots) for s in sources)
        self._matchers = self._match_with_around()

    def _match_with_around(self) -> dict[str, tuple[Template, ...]]:
        return {
            intent: tuple(Template.concat(self._lead, t, self._trail) for t in parsed)
            for intent, parsed in self._templates.items()
        }

    @property
    def intents(self) -> tuple[str, ...]:
        return tuple(self._templates)

    @property
    def slots(self) -> Mapping[str, Slot]:
        return MappingProxyType(self._slots)

    def parse(self, text: str) -> Intent | None:
        """The intent `text` expresses, or None if it is no command."""
        words = split_words(text)
        if not words:
            return None
        for intent, matchers in self._matchers.items():
            for matcher in matchers:
                bindings = matcher.match(words, self._slots)
                if bindings is not None:
                    return Intent(intent, bindings, text=text)
        return None

    def around_words(self) -> tuple[str, ...]:
        """The optional words around every command ("eva", "please", ...)."""
        return tuple(
            dict.fromkeys(
                w for t in (self._lead, self._trail) for p in t.phrases({}) for w in p.split()
            )
        )

    def phrases(self) -> tuple[str, ...]:
        """Every command phrase, without the optional "eva"/"please" around it."""
        return tuple(
            dict.fromkeys(
                phrase
                for parsed in self._templates.values()
                for template in parsed
                for phrase in template.phrases(self._slots)
            )
        )

    def to_jsgf(self, grammar: str = "eva") -> str:
        """A JSGF grammar: public `<command>` for any intent, and one public rule per intent.

        Templates using an open slot, or a closed slot with no values yet, are left out (see
        `Template.to_jsgf`), and each omission is noted in a comment.
        """
        rules, notes = [], []
        lead, trail = self._lead.to_jsgf({}), self._trail.to_jsgf({})
        for intent, parsed in self._templates.items():
            bodies = []
            for template in parsed:
                body = template.to_jsgf(self._slots)
                if body is None:
                    notes.append(f"// {intent}: {template.source!r} left out (open or empty slot)")
                else:
                    bodies.append(body)
            if bodies:
                rules.append((intent, " | ".join(bodies)))
        if not rules:
            raise ValueError("no command of this language can be written in JSGF")
        lines = [
            "#JSGF V1.0;",
            f"grammar {grammar};",
            *notes,
            "public <command> = " + " | ".join(f"<{intent}>" for intent, _ in rules) + ";",
            *(f"public <{intent}> = {lead} ( {body} ) {trail};" for intent, body in rules),
            *filter(None, (slot.to_jsgf(name) for name, slot in self._slots.items())),
        ]
        return "\n".join(lines) + "\n"

    def waking(self) -> CommandLanguage:
        """A copy that takes a command only after the wake word ("eva follow me")."""
        language = copy.copy(self)
        language._lead, language._trail = (Template.parse(part, ()) for part in self._wake)
        language._matchers = language._match_with_around()
        return language

    def restricted_to(self, intents: Iterable[str]) -> CommandLanguage:
        """A copy that knows only `intents` (those allowed in the chart's current state)."""
        keep = set(intents)
        language = copy.copy(self)
        language._templates = {i: t for i, t in self._templates.items() if i in keep}
        language._matchers = {i: m for i, m in self._matchers.items() if i in keep}
        return language

    def for_recognition(self, open_values: Iterable[str]) -> CommandLanguage:
        """A copy for recogniser grammars: every open slot closed to `open_values`.

        A recogniser can only hear words it is given, so a new person's name comes from a
        list (e.g. `COMMON_NAMES`); `parse` on the original still takes any name typed.
        """
        values = tuple(open_values)
        language = copy.copy(self)
        language._slots = {
            name: Slot.closed(values) if slot.is_open else slot
            for name, slot in self._slots.items()
        }
        return language

    def with_slot_values(
        self, slot_name: str, values: Iterable[str] | Mapping[str, str]
    ) -> CommandLanguage:
        """A copy whose closed slot `slot_name` accepts exactly `values` (e.g. enrolled names)."""
        slot = self._slots.get(slot_name)
        if slot is None:
            raise ValueError(f"no slot <{slot_name}> (slots: {', '.join(self._slots) or 'none'})")
        if slot.is_open:
            raise ValueError(f"slot <{slot_name}> is open; it has no list of values to replace")
        # Templates name slots rather than hold them, so the copy shares the parsed trees.
        language = copy.copy(self)
        language._slots = {**self._slots, slot_name: Slot.closed(values)}
        return language


DIRECTIONS = Slot.closed(
    {
        "left": "left",
        "right": "right",
        "up": "up",
        "down": "down",
        "ahead": "ahead",
        "straight": "ahead",
        "straight ahead": "ahead",
        "forward": "ahead",
    }
)

# The object classes Eva can be asked to find: the thesis's (table 7.1) and its spoken words
# (table 7.2). Spoken form -> class name, so "plane" finds the airplane.
OBJECTS: Mapping[str, str] = MappingProxyType(
    {
        "mug": "mug",
        "cup": "cup",
        "banana": "banana",
        "apple": "apple",
        "bowl": "bowl",
        "hammer": "hammer",
        "car": "car",
        "airplane": "airplane",
        "plane": "airplane",
        "horse": "horse",
        "bottle": "bottle",
        "microphone": "microphone",
    }
)

# A new person's name can be any words, so "learn person" takes an open slot.
NEW_PERSON = Slot.open(max_words=3)

# Names a recogniser listens for after "learn person" (see `for_recognition`): common first
# names, English and German, each in the pocketsphinx and typical vosk vocabularies.
COMMON_NAMES = (
    "Anna",
    "Maria",
    "Emma",
    "Laura",
    "Julia",
    "Sarah",
    "Lisa",
    "Paul",
    "Peter",
    "Thomas",
    "Michael",
    "David",
    "John",
    "James",
    "Robert",
    "Daniel",
    "Martin",
    "Markus",
    "Stefan",
    "Andreas",
    "Alexander",
    "Lukas",
    "Max",
    "Tom",
    "Ben",
    "Mary",
    "Linda",
    "Susan",
    "Karen",
)

ENGLISH_TEMPLATES: Mapping[str, Sequence[str]] = MappingProxyType(
    {
        "hello": (
            "(hello | hi | hey) [there] [eva]",
            "good (morning | afternoon | evening) [eva]",
        ),
        "how_are_you": (
            "how are you [doing] [today]",
            "(how's | how is) it going",
        ),
        "follow": (
            "follow [me | <name>]",
            "start following [me | <name>]",
            "track (me | <name>)",
        ),
        "stop": (
            "stop [it | that | now]",
            "stop (following | tracking) [me | <name>]",
            "halt",
            "(that's | that is) enough",
        ),
        "look": ("look <direction>",),
        "sleep": ("[go to] sleep [now]",),
        "goodbye": (
            "(goodbye | good bye | bye [bye]) [eva]",
            "see you [later | soon]",
            "good night [eva]",
        ),
        "learn_person": (
            "learn [a | the] [new] person [<person>]",
            "(learn | remember) my face",
            "my name is <person>",
        ),
        "who_am_i": (
            "who am i",
            "do you know me",
            "(what's | what is) my name",
        ),
        "classify_object": (
            "(what's | what is) (this | that)",
            "classify [the | this] object",
            "what do you see",
        ),
        "find": ("(find | search [for]) [the | a | my] <object>",),
        "good_job": (
            "(good | great | nice) job",
            "well done",
        ),
        "again": (
            "again",
            "say [that | it] again",
            "repeat [that | it]",
            "pardon",
        ),
    }
)


# Answers to Eva's yes-or-no questions: intents only while a question is open, so a lone
# "yes" or "no" is no command otherwise (see `answers` below).
ENGLISH_ANSWERS: Mapping[str, Sequence[str]] = MappingProxyType(
    {
        "yes": ("yes [please]", "yeah", "sure", "(ok | okay) [do it]", "do it"),
        "no": ("no [thanks | thank you]", "nope", "(don't | do not) [do it]"),
    }
)


def english(
    names: Iterable[str] = (),
    objects: Iterable[str] | Mapping[str, str] = OBJECTS,
    answers: bool = False,
) -> CommandLanguage:
    """The default English commands: `names` (enrolled people) as <name>, `objects` as <object>.

    `answers` adds the yes/no intents for the chart, which allows them only while it asks.
    """
    return CommandLanguage(
        {**ENGLISH_TEMPLATES, **(ENGLISH_ANSWERS if answers else {})},
        {
            "name": Slot.closed(names),
            "direction": DIRECTIONS,
            "person": NEW_PERSON,
            "object": Slot.closed(objects),
        },
    )


ENGLISH = english()

LANGUAGES = ("en", "de")


def command_language(
    code: str, names: Iterable[str] = (), answers: bool = False
) -> CommandLanguage:
    """The command language for a config word ("en" or "de") with `names` enrolled."""
    if code == "en":
        return english(names, answers=answers)
    if code == "de":
        from speech.german import german

        return german(names, answers=answers)
    raise ValueError(f"unknown speech language {code!r}; choose one of {', '.join(LANGUAGES)}")
