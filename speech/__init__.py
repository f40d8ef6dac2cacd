"""Speech input: recognised utterances, the command language (text -> Intent), command files."""

from speech.command_file import (
    CommandFileProblem,
    Commands,
    TimedCommand,
    iter_commands,
    open_commands,
    read_commands,
)
from speech.commands import DIRECTIONS, ENGLISH, ENGLISH_TEMPLATES, CommandLanguage, english
from speech.grammar import Slot, Template, normalise, split_words
from speech.utterance import Intent, Utterance

__all__ = [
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
