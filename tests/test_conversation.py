"""Whole simulated sessions as a user has them: questions Eva asks, German, a spoken script."""

import shutil

import pytest

from app.config import Config, set_value
from app.runner import RunOptions, run_session


def session(tmp_path, script, **settings):
    """The transcript and report of a simulated session driven by `script` lines."""
    commands = tmp_path / "commands.txt"
    commands.write_text(script, encoding="utf-8")
    config = Config()
    for key, value in {"speaker.kind": "transcript", "objects.depth": "none", **settings}.items():
        set_value(config, key, value)
    options = RunOptions(simulated=True, commands=str(commands), data_dir=str(tmp_path / "data"))
    code, report = run_session(config, options)
    assert code == 0, report["problems"]
    return report["transcript"], report


def test_learning_someone_known_again_waits_for_yes_or_no(tmp_path):
    transcript, report = session(
        tmp_path,
        "0.5 learn person Anna\n"
        "6.0 learn person anna\n"
        "7.0 follow me\n"  # no answer to the question: asked again
        "8.0 no\n"
        "9.0 yes\n"  # the question is closed now
        "10.0 goodbye\n",
        **{"faces.images_per_person": 10},
    )
    assert transcript == [
        "Please look at me, Anna.",
        "Nice to meet you, Anna.",
        "I already know Anna. Shall I learn more of Anna's face? Please say yes or no.",
        "Please say yes or no.",
        "OK, I learn nothing more of Anna.",
        "Sorry, please say that again.",
        "Goodbye!",
    ]
    assert "confirm" in report["states"] and "follow_face" not in report["states"]


def test_yes_learns_more_of_a_known_person(tmp_path):
    from facedb import FaceDB

    transcript, _ = session(
        tmp_path,
        "0.5 learn person Anna\n6.0 learn person Anna\n7.0 yes\n13.0 goodbye\n",
        **{"faces.images_per_person": 10},
    )
    assert transcript[-2:] == ["Thank you, Anna, I know you better now.", "Goodbye!"]
    db = FaceDB(tmp_path / "data")
    assert [(p.name, p.images) for p in db.people()] == [("Anna", 20)]
    db.close()


def test_german_config_talks_german(tmp_path):
    transcript, report = session(
        tmp_path,
        "0.5 hallo\n1.5 wer bin ich\n3.0 folge mir\n5.0 stopp\n6.0 tschüss\n",
        **{"speech.language": "de"},
    )
    assert transcript == [
        "Hallo, ich bin Eva.",
        "Lass mich dich ansehen.",
        "Ich kenne dich noch nicht.",
        "OK, ich folge dir.",
        "OK, ich habe aufgehört.",
        "Tschüss!",
    ]
    assert [c["intent"] for c in report["commands"]] == [
        "hello",
        "who_am_i",
        "follow",
        "stop",
        "goodbye",
    ]


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_spoken_script_is_heard_with_the_grammar_of_the_moment():
    from app.listening import SpokenScript
    from app.schedule import CommandSchedule
    from speech.command_file import TimedCommand
    from speech.commands import english
    from speech.engines import make_recognizer

    language = english(answers=True)
    lines = ["follow me", "what is this", "follow me"]
    script = CommandSchedule([TimedCommand(t, text, t) for t, text in enumerate(lines, 1)])
    recognizer = make_recognizer("pocketsphinx", language, adaptation="espeak")
    spoken = SpokenScript(script, recognizer, language, threshold=0.5)
    assert [c.text for _, c in spoken.due(2.5)] == ["follow me", "what is this"]
    # Now only "what is this" and "stop" may be said: "follow me" is not heard as a command,
    # neither first nor when said again, more slowly.
    spoken.listen_for(language.restricted_to({"classify_object", "stop"}))
    assert [c.text for _, c in spoken.due(3.5)] == ["", ""]
    assert spoken.exhausted and [h["said"] for h in spoken.heard] == [*lines, "follow me"]


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_with_the_wake_word_only_commands_after_eva_are_heard():
    from app.listening import SpokenScript
    from app.schedule import CommandSchedule
    from speech.commands import english
    from speech.engines import make_recognizer

    language = english()
    recognizer = make_recognizer("pocketsphinx", language, adaptation="espeak")
    spoken = SpokenScript(CommandSchedule([]), recognizer, language, wake_word=True)
    spoken.listen_for(language)  # as the session does at start
    # Without "eva" it is no command: at most a word of one heard alone (the garbage path).
    assert language.parse(spoken.hear("follow me").text) is None
    heard = spoken.hear("eva follow me")
    assert heard.text == "eva follow me" and heard.confidence >= 0.5


def test_the_object_models_classes_join_the_grammar_once_it_is_loaded(tmp_path):
    import numpy as np

    from app.devices import build, session_language
    from app.schedule import CommandSchedule
    from app.session import SimulatedSession
    from perception.esf import EsfSettings
    from perception.object_classifier import ObjectClassifier, ObjectModel
    from perception.render_views import ViewSettings
    from states.background_model import BackgroundModel
    from states.chart import EvaChart

    config = Config()
    set_value(config, "objects.depth", "none")
    built = build(config, simulated=True, data=tmp_path / "data")
    rng = np.random.default_rng(0)
    classifier = ObjectClassifier(n_estimators=3).fit(rng.random((6, 4)), ["teapot", "cup"] * 3)
    session = SimulatedSession(
        built.robot, built.world, session_language(config), CommandSchedule([])
    )
    session.chart = EvaChart(built.robot)
    # a model that is loaded when first asked for (the chart's start loads a configured one)
    built.robot.objects = BackgroundModel(
        lambda progress: ObjectModel(classifier, EsfSettings(), ViewSettings(), "test")
    )
    assert session._listening().parse("find the teapot") is None  # not loaded yet
    assert built.robot.objects.wait(timeout=10)
    found = session._listening().parse("find the teapot")
    assert found is not None and found.slots == {"object": "teapot"}
    assert session._listening().parse("find the mug").slots == {"object": "mug"}  # still known
