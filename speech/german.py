"""The German command language: the same intents and canonical slot values as the English one.

Slot values come back in the English canonical form ("links" -> "left", "Tasse" -> "mug"), so
the chart and the replies need no second set of names; only what is said differs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType

from speech.commands import NEW_PERSON, CommandLanguage
from speech.grammar import Slot

GERMAN_AROUND = ("[ [hey | hallo] eva [bitte] | bitte [eva] ]", "[bitte]")
GERMAN_WAKE = ("[hey | hallo] eva [bitte]", "[bitte]")

GERMAN_DIRECTIONS = Slot.closed(
    {
        "links": "left",
        "nach links": "left",
        "rechts": "right",
        "nach rechts": "right",
        "nach oben": "up",
        "hoch": "up",
        "oben": "up",
        "nach unten": "down",
        "runter": "down",
        "unten": "down",
        "geradeaus": "ahead",
        "nach vorne": "ahead",
    }
)

GERMAN_OBJECTS: Mapping[str, str] = MappingProxyType(
    {
        "tasse": "mug",
        "becher": "mug",
        "banane": "banana",
        "apfel": "apple",
        "schüssel": "bowl",
        "hammer": "hammer",
        "auto": "car",
        "flugzeug": "airplane",
        "pferd": "horse",
        "flasche": "bottle",
        "mikrofon": "microphone",
    }
)

GERMAN_TEMPLATES: Mapping[str, Sequence[str]] = MappingProxyType(
    {
        "hello": (
            "(hallo | hi | servus | grüß gott) [eva]",
            "guten (morgen | tag | abend) [eva]",
        ),
        "how_are_you": ("wie geht (es | 's) [dir] [heute]", "wie geht's [dir] [heute]"),
        "follow": ("(folge | folg) [mir | <name>]", "verfolge (mich | <name>)"),
        "stop": (
            "(stopp | stop | halt | anhalten)",
            "hör auf [mir zu folgen]",
            "(es | das) reicht",
        ),
        "look": ("(schau | sieh | guck) <direction>",),
        "sleep": ("(schlaf | schlafe) [jetzt]", "geh schlafen"),
        "goodbye": ("(tschüss | tschüs | ciao) [eva]", "auf wiedersehen", "gute nacht [eva]"),
        "learn_person": (
            "(lerne | lern) [eine | die] [neue] person [<person>]",
            "merk dir mein gesicht",
            "ich heiße <person>",
        ),
        "who_am_i": ("wer bin ich", "kennst du mich", "wie heiße ich"),
        "classify_object": (
            "was ist (das | dies)",
            "(erkenne | klassifiziere) [das] objekt",
            "was siehst du",
        ),
        "find": (
            "(finde | such | suche) [den | die | das | einen | eine | ein | mein | meine] <object>",
        ),
        "good_job": ("gut gemacht", "sehr gut", "(super | prima | toll)"),
        "again": ("(noch einmal | nochmal)", "wiederhole [das]", "wie bitte"),
    }
)


GERMAN_ANSWERS: Mapping[str, Sequence[str]] = MappingProxyType(
    {
        "yes": ("ja [bitte | gerne]", "(ok | okay) [mach das]", "mach das"),
        "no": ("nein [danke]", "lieber nicht", "(nicht | mach das nicht)"),
    }
)


def german(
    names: Iterable[str] = (),
    objects: Iterable[str] | Mapping[str, str] = GERMAN_OBJECTS,
    answers: bool = False,
) -> CommandLanguage:
    """The German commands: `names` (enrolled people) as <name>, `objects` as <object>.

    `answers` adds the yes/no intents, as `speech.commands.english` does.
    """
    return CommandLanguage(
        {**GERMAN_TEMPLATES, **(GERMAN_ANSWERS if answers else {})},
        {
            "name": Slot.closed(names),
            "direction": GERMAN_DIRECTIONS,
            "person": NEW_PERSON,
            "object": Slot.closed(objects),
        },
        around=GERMAN_AROUND,
        wake=GERMAN_WAKE,
    )


GERMAN = german()
