"""Speech input: utterances, the command languages (text -> Intent), command files, engines."""

from speech.command_file import (
    CommandFileProblem,
    Commands,
    TimedCommand,
    iter_commands,
    open_commands,
    read_commands,
)
from speech.commands import (
    COMMON_NAMES,
    DIRECTIONS,
    ENGLISH,
    ENGLISH_TEMPLATES,
    LANGUAGES,
    OBJECTS,
    CommandLanguage,
    command_language,
    english,
)
from speech.grammar import Slot, Template, normalise, split_words
from speech.utterance import Intent, Utterance

__all__ = [
    "COMMON_NAMES",
    "LANGUAGES",
    "OBJECTS",
    "command_language",
    "DIRECTIONS",
    "ENGLISH",
    "ENGLISH_TEMPLATES",
    "CommandFileProblem",
    "CommandLanguage",
    "Commands",
    "Intent",
    "Slot",
    "Template",
    "TimedCommand",
    "Utterance",
    "english",
    "iter_commands",
    "normalise",
    "open_commands",
    "read_commands",
    "split_words",
]
