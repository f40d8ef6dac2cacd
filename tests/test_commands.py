"""The command language: template grammar, matching, phrase lists, JSGF and the English set."""

import dataclasses

import pytest

from speech import (
    ENGLISH,
    CommandLanguage,
    Intent,
    Slot,
    Template,
    Utterance,
    english,
    normalise,
    split_words,
)
from speech.commands import command_language

NAMES = ["Anna", "Anna Maria", "José", "O'Brien"]


@pytest.fixture(scope="module")
def named():
    return english(NAMES)


def test_utterance_and_intent_are_frozen_with_defaults():
    utterance = Utterance("look left")
    assert (utterance.confidence, utterance.alternatives, utterance.start, utterance.end) == (
        1.0,
        (),
        None,
        None,
    )
    intent = Intent("stop")
    assert intent.slots == {} and intent.confidence == 1.0 and intent.text == ""
    with pytest.raises(dataclasses.FrozenInstanceError):
        intent.name = "look"  # type: ignore[misc]


def test_intent_equality_ignores_the_text_it_came_from():
    assert Intent("look", {"direction": "left"}, text="Look left!") == Intent(
        "look", {"direction": "left"}
    )
    assert Intent("look", {"direction": "left"}) != Intent("look", {"direction": "right"})


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("  Hello,   EVA!! ", ("hello", "eva")),
        ("That’s enough.", ("that's", "enough")),
        ("'quoted' words", ("quoted", "words")),
        ("good-bye -- now", ("good-bye", "now")),
        ("ÉVA, Straße", ("éva", "strasse")),
        ("look\tleft\n", ("look", "left")),
        ("?!...", ()),
    ],
)
def test_normalise(text, words):
    assert normalise(text) == words


def test_split_words_keeps_the_written_case():
    assert split_words("Learn person Anna-Lena!") == ["Learn", "person", "Anna-Lena"]


def language(templates, **slots):
    return CommandLanguage(templates, slots)


def test_optional_words():
    lang = language({"how": ["how are you [doing] [today]"]})
    for text in [
        "how are you",
        "how are you doing",
        "how are you today",
        "how are you doing today",
    ]:
        assert lang.parse(text) == Intent("how"), text
    assert lang.parse("how are you today doing") is None
    assert lang.parse("how are") is None


def test_alternatives_and_optional_alternatives():
    lang = language({"go": ["(walk | run fast | go) [home | to bed]"]})
    assert lang.parse("run fast to bed") == Intent("go")
    assert lang.parse("walk") == Intent("go")
    assert lang.parse("run") is None
    assert lang.parse("walk to") is None


def test_closed_slot_returns_the_canonical_spelling(named):
    assert named.parse("follow anna") == Intent("follow", {"name": "Anna"})
    assert named.parse("FOLLOW JOSÉ") == Intent("follow", {"name": "José"})
    assert named.parse("follow o’brien") == Intent("follow", {"name": "O'Brien"})


def test_multi_word_slot_value_wins_over_its_prefix(named):
    assert named.parse("follow anna maria") == Intent("follow", {"name": "Anna Maria"})
    assert named.parse("follow maria") is None


def test_slot_aliases_map_to_one_value():
    assert ENGLISH.parse("look straight") == Intent("look", {"direction": "ahead"})
    assert ENGLISH.parse("look straight ahead") == Intent("look", {"direction": "ahead"})
    assert ENGLISH.parse("look left") == Intent("look", {"direction": "left"})


def test_open_slot_takes_one_to_three_words_as_written():
    lang = language({"learn": ["learn person <name>"]}, name=Slot.open())
    assert lang.parse("Learn person Anna") == Intent("learn", {"name": "Anna"})
    assert lang.parse("learn person Mary Ann Smith") == Intent("learn", {"name": "Mary Ann Smith"})
    assert lang.parse("learn person a b c d") is None
    assert lang.parse("learn person") is None
    assert lang.parse("eva learn person Bob please") == Intent("learn", {"name": "Bob"})


def test_unbound_optional_slot_is_absent_from_the_intent(named):
    assert named.parse("follow me") == Intent("follow", {})
    assert named.parse("follow") == Intent("follow", {})


def test_earlier_intent_wins_when_two_match():
    lang = language({"first": ["hello [there]"], "second": ["hello there", "bye"]})
    assert lang.parse("hello there").name == "first"
    assert lang.parse("bye").name == "second"
    swapped = language({"second": ["hello there"], "first": ["hello [there]"]})
    assert swapped.parse("hello there").name == "second"


def test_case_and_punctuation_do_not_matter():
    assert ENGLISH.parse("LOOK, Left!!!") == Intent("look", {"direction": "left"})
    assert ENGLISH.parse("  that's   enough. ") == Intent("stop")
    assert ENGLISH.parse("That’s enough") == Intent("stop")


@pytest.mark.parametrize(
    "text",
    [
        "eva look up",
        "Hey Eva, look up",
        "please look up",
        "look up please",
        "Eva, please look up, please.",
        "please eva look up",
    ],
)
def test_leading_eva_and_please_are_ignored(text):
    assert ENGLISH.parse(text) == Intent("look", {"direction": "up"})


def test_intent_keeps_the_original_text():
    assert ENGLISH.parse("Eva, STOP!").text == "Eva, STOP!"


@pytest.mark.parametrize(
    "text",
    [
        "",
        "   ",
        "?!",
        "apple",
        "well",
        "good",
        "you",
        "are",
        "how",
        "banana split",
        "follow the",
        "follow bob",
        "look",
        "look sideways",
        "eva",
        "please",
        "please please",
        "I said stop",
        "stop the car now",
        "could you look left for me",
        "hello hello hello",
    ],
)
def test_text_that_is_no_command(text, named):
    assert ENGLISH.parse(text) is None
    assert named.parse(text) is None


@pytest.mark.parametrize(
    ("text", "intent"),
    [
        ("hello", "hello"),
        ("Hi!", "hello"),
        ("hello eva", "hello"),
        ("hey eva", "hello"),
        ("good morning", "hello"),
        ("how are you", "how_are_you"),
        ("how are you doing today", "how_are_you"),
        ("how's it going", "how_are_you"),
        ("follow me", "follow"),
        ("start following", "follow"),
        ("track me", "follow"),
        ("stop", "stop"),
        ("stop following", "stop"),
        ("halt", "stop"),
        ("that is enough", "stop"),
        ("sleep", "sleep"),
        ("go to sleep", "sleep"),
        ("goodbye", "goodbye"),
        ("bye", "goodbye"),
        ("good bye", "goodbye"),
        ("see you", "goodbye"),
    ],
)
def test_english_intents(text, intent):
    assert ENGLISH.parse(text) == Intent(intent)


def test_english_intent_names():
    assert ENGLISH.intents == (
        "hello",
        "how_are_you",
        "follow",
        "stop",
        "look",
        "sleep",
        "goodbye",
        "learn_person",
        "who_am_i",
        "classify_object",
        "find",
        "good_job",
        "again",
    )


# The synthetic set's phrases (issue 6): these are commands, the lone words are not.
SYNTHETIC_COMMANDS = {
    "HELLO": Intent("hello"),
    "HOW ARE YOU": Intent("how_are_you"),
    "FOLLOW": Intent("follow"),
    "FOLLOW ME": Intent("follow"),
    "STOP": Intent("stop"),
    "STOP FOLLOWING": Intent("stop"),
    "LEARN PERSON": Intent("learn_person"),
    "LEARN PERSON ANNA": Intent("learn_person", {"person": "ANNA"}),
    "WHO AM I": Intent("who_am_i"),
    "WHAT IS THIS": Intent("classify_object"),
    "CLASSIFY OBJECT": Intent("classify_object"),
    "LOOK LEFT": Intent("look", {"direction": "left"}),
    "LOOK DOWN": Intent("look", {"direction": "down"}),
    "GOOD JOB": Intent("good_job"),
    "GOODBYE": Intent("goodbye"),
    "BYE": Intent("goodbye"),
    "SLEEP": Intent("sleep"),
    "FIND MUG": Intent("find", {"object": "mug"}),
    "FIND BANANA": Intent("find", {"object": "banana"}),
    "FIND HAMMER": Intent("find", {"object": "hammer"}),
    "SEARCH CAR": Intent("find", {"object": "car"}),
    "AGAIN": Intent("again"),
}
LONE_WORDS = "AIRPLANE APPLE ARE BANANA BOWL CAR DONE EVA FIND GOOD HAMMER HOW JOB LOOK MUG".split()
LONE_WORDS += "SEARCH START WELL WHO YOU".split()


@pytest.mark.parametrize(("text", "intent"), SYNTHETIC_COMMANDS.items())
def test_synthetic_set_phrases_are_commands(text, intent):
    assert ENGLISH.parse(text) == intent


@pytest.mark.parametrize("word", LONE_WORDS)
def test_lone_words_of_the_synthetic_set_are_no_commands(word):
    assert ENGLISH.parse(word) is None


def test_learn_person_takes_any_new_name_as_said():
    assert ENGLISH.parse("learn person Zoë Ann") == Intent("learn_person", {"person": "Zoë Ann"})
    assert ENGLISH.parse("my name is Bob") == Intent("learn_person", {"person": "Bob"})
    assert ENGLISH.parse("learn person") == Intent("learn_person")


def test_find_only_knows_object_classes_and_maps_aliases():
    assert ENGLISH.parse("search for the plane") == Intent("find", {"object": "airplane"})
    assert ENGLISH.parse("find the unicorn") is None
    assert english(objects=["unicorn"]).parse("find unicorn") == Intent(
        "find", {"object": "unicorn"}
    )


def test_for_recognition_closes_open_slots_but_parse_stays_open():
    closed = ENGLISH.for_recognition(["Anna", "Paul"])
    assert (
        "learn person anna" in closed.phrases() and "learn person <person>" not in closed.phrases()
    )
    assert closed.parse("learn person anna") == Intent("learn_person", {"person": "Anna"})
    assert closed.parse("learn person bob") is None
    assert ENGLISH.parse("learn person bob") == Intent("learn_person", {"person": "bob"})


@pytest.mark.parametrize(
    ("text", "intent"),
    [
        ("folge mir", Intent("follow")),
        ("Lerne Person Anna", Intent("learn_person", {"person": "Anna"})),
        ("wer bin ich", Intent("who_am_i")),
        ("was ist das", Intent("classify_object")),
        ("Stopp!", Intent("stop")),
        ("hallo", Intent("hello")),
        ("tschüss", Intent("goodbye")),
        ("Eva, schau nach links bitte", Intent("look", {"direction": "left"})),
        ("finde die Tasse", Intent("find", {"object": "mug"})),
        ("gut gemacht", Intent("good_job")),
        ("noch einmal", Intent("again")),
    ],
)
def test_german_intents_have_english_canonical_values(text, intent):
    assert command_language("de").parse(text) == intent


def test_german_and_english_share_intents_but_not_words():
    german, english_ = command_language("de"), command_language("en")
    assert german.intents == english_.intents
    assert german.parse("follow me") is None and english_.parse("folge mir") is None
    assert "bitte" in german.around_words() and "please" in english_.around_words()
    with pytest.raises(ValueError, match="unknown speech language 'fr'"):
        command_language("fr")


def test_with_slot_values_returns_a_new_language():
    enrolled = ENGLISH.with_slot_values("name", ["Bob"])
    assert enrolled.parse("follow bob") == Intent("follow", {"name": "Bob"})
    assert ENGLISH.parse("follow bob") is None
    assert enrolled.with_slot_values("name", ["Carl"]).parse("follow bob") is None
    with pytest.raises(ValueError, match="no slot <nobody>"):
        ENGLISH.with_slot_values("nobody", ["Bob"])
    learner = language({"learn": ["learn <who>"]}, who=Slot.open())
    with pytest.raises(ValueError, match="open"):
        learner.with_slot_values("who", ["Bob"])


def test_slot_values_must_be_words_and_unambiguous():
    with pytest.raises(ValueError, match="no word"):
        Slot.closed(["Anna", "!!"])
    with pytest.raises(ValueError, match="both 'Anna' and 'ANNA'"):
        Slot.closed(["Anna", "ANNA"])
    with pytest.raises(TypeError):
        Slot.closed("Anna")
    with pytest.raises(ValueError, match="max_words"):
        Slot.open(0)


@pytest.mark.parametrize(
    ("template", "message"),
    [
        ("", "position 0: the template is empty"),
        ("look (left | right", "position 5: '\\(' is never closed"),
        ("look [left", "position 5: '\\[' is never closed"),
        ("look left)", "position 9: '\\)' closes nothing"),
        ("look left ]", "position 10: '\\]' closes nothing"),
        ("look (left ]", "position 11: '\\]' cannot close '\\(' from position 5"),
        ("look (left | )", "position 13: empty alternative"),
        ("look ( | left)", "position 7: empty alternative"),
        ("look []", "position 6: empty alternative"),
        ("look left |", "position 11: empty alternative"),
        ("follow <nobody>", "position 7: unknown slot <nobody> \\(known slots: direction\\)"),
        ("follow <>", "position 7: <> is not a valid slot name"),
        ("follow <name", "position 7: '<' is not part of a slot"),
        ("follow name>", "position 11: '>' is not part of a slot"),
    ],
)
def test_template_syntax_errors_name_template_and_position(template, message):
    with pytest.raises(ValueError, match=message) as error:
        CommandLanguage({"x": [template]}, {"direction": Slot.closed(["left"])})
    assert repr(template) in str(error.value)


def test_templates_must_be_a_list():
    with pytest.raises(ValueError, match="non-empty list"):
        CommandLanguage({"look": "look left"})
    with pytest.raises(ValueError, match="non-empty list"):
        CommandLanguage({"look": []})
    with pytest.raises(ValueError, match="identifier"):
        CommandLanguage({"command": ["look"]})


def test_phrases_enumerates_a_small_grammar_exactly():
    lang = language(
        {
            "follow": ["follow [me | <name>]", "(track | watch) <name> now"],
            "learn": ["learn <who>"],
        },
        name=Slot.closed(["Anna", "Bob Smith"]),
        who=Slot.open(),
    )
    assert set(lang.phrases()) == {
        "follow me",
        "follow anna",
        "follow bob smith",
        "follow",
        "track anna now",
        "track bob smith now",
        "watch anna now",
        "watch bob smith now",
        "learn <who>",
    }
    assert len(lang.phrases()) == len(set(lang.phrases()))


def test_english_phrases_are_all_accepted(named):
    phrases = named.phrases()
    assert {"hello", "follow anna maria", "look straight", "go to sleep", "see you"} <= set(phrases)
    assert "follow <name>" not in phrases
    for phrase in phrases:
        assert named.parse(phrase) is not None, phrase


def test_template_phrases_and_jsgf_come_from_one_tree():
    slots = {"d": Slot.closed(["left", "right"])}
    template = Template.parse("look [to the] <d>", slots)
    assert template.phrases(slots) == [
        "look to the left",
        "look to the right",
        "look left",
        "look right",
    ]
    assert template.to_jsgf(slots) == "look [ to the ] <slot_d>"
    assert template.match(["Look", "RIGHT"], slots) == {"d": "right"}


def test_to_jsgf_contains_rules_and_alternatives(named):
    jsgf = named.to_jsgf()
    lines = jsgf.splitlines()
    assert lines[:2] == ["#JSGF V1.0;", "grammar eva;"]
    assert (
        "public <command> = <hello> | <how_are_you> | <follow> | <stop> | <look> | <sleep> "
        "| <goodbye> | <learn_person> | <who_am_i> | <classify_object> | <find> | <good_job> "
        "| <again>;" in lines
    )
    for intent in named.intents:
        assert any(line.startswith(f"public <{intent}> = ") for line in lines), intent
    assert (
        "<slot_direction> = straight ahead | left | right | up | down | ahead | straight | forward;"
        in lines
    )
    assert "<slot_name> = anna maria | anna | josé | o'brien;" in lines
    assert "follow [ me | <slot_name> ]" in jsgf
    assert "( hello | hi | hey )" in jsgf


def test_to_jsgf_leaves_out_open_and_empty_slots():
    lang = language(
        {"learn": ["learn person <who>", "remember [me | <who>]"], "follow": ["follow <name>"]},
        who=Slot.open(),
        name=Slot.closed([]),
    )
    jsgf = lang.to_jsgf()
    assert "// learn: 'learn person <who>' left out" in jsgf
    assert "// follow: 'follow <name>' left out" in jsgf
    assert "public <command> = <learn>;" in jsgf
    assert "( remember [ me ] )" in jsgf
    assert "VOID" not in jsgf and "slot_who" not in jsgf and "slot_name" not in jsgf


def test_jsgf_is_accepted_by_pocketsphinx(named, tmp_path):
    pocketsphinx = pytest.importorskip("pocketsphinx")
    for lang in (named, ENGLISH):
        path = tmp_path / "eva.gram"
        path.write_text(lang.to_jsgf(), encoding="utf-8")
        jsgf = pocketsphinx.Jsgf(str(path))
        fsg = jsgf.build_fsg(jsgf.get_rule("eva.command"), pocketsphinx.LogMath(), 1.0)
        for phrase in lang.phrases():
            # Open slots are left out of JSGF; recognisers get them closed (for_recognition).
            assert fsg.accept(phrase) != ("<" in phrase), phrase
        assert fsg.accept("hey eva please look left please")
        assert not fsg.accept("apple")


def test_answers_are_intents_only_when_asked_for():
    assert english().parse("yes") is None  # a lone "yes" is no command
    with_answers = english(answers=True)
    assert with_answers.parse("yes please").name == "yes"
    assert with_answers.parse("no thanks").name == "no"
    assert command_language("de", answers=True).parse("nein danke").name == "no"


def test_restricted_language_knows_only_the_intents_allowed_now():
    asking = english(answers=True).restricted_to({"yes", "no", "stop"})
    assert set(asking.intents) == {"yes", "no", "stop"}
    assert asking.parse("follow me") is None and asking.parse("stop").name == "stop"
    assert "<follow>" not in asking.to_jsgf() and "<yes>" in asking.to_jsgf()


def test_wake_word_makes_the_name_obligatory():
    waking = english().waking()
    assert waking.parse("follow me") is None
    assert waking.parse("eva follow me").name == "follow"
    assert waking.parse("hey eva stop please").name == "stop"
    assert command_language("de").waking().parse("folge mir") is None
    assert command_language("de").waking().parse("hallo eva folge mir").name == "follow"
