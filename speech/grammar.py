"""A tiny template language for commands: parsed once, it matches words and lists its phrases.

Syntax: plain words; `[ ... ]` optional; `( a | b c )` alternatives; `[ a | b ]` optional
alternatives; `<slot>` a slot. Slots are defined outside the templates (see `Slot`), so the
same template serves whatever names are enrolled. Matching, phrase lists and JSGF all walk
the same tree, so a recogniser's vocabulary can never drift from what the parser accepts.
"""

from __future__ import annotations

import itertools
import re
import unicodedata
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

# Speech engines and keyboards write several look-alikes; fold them so "that’s" == "that's".
_APOSTROPHES = "'\u2018\u2019\u02bc"
_HYPHENS = "-\u2010\u2011"
# A word: letters, digits and marks, with single apostrophes or hyphens only inside it.
_WORD = re.compile(r"[^\s'\-]+(?:['\-][^\s'\-]+)*")


def split_words(text: str) -> list[str]:
    """The words of `text` as written: punctuation dropped, inner apostrophes and hyphens kept."""
    chars = []
    for ch in unicodedata.normalize("NFKC", text):
        if ch in _APOSTROPHES:
            chars.append("'")
        elif ch in _HYPHENS:
            chars.append("-")
        elif unicodedata.category(ch)[0] in "LNM":
            chars.append(ch)
        else:
            chars.append(" ")
    return _WORD.findall("".join(chars))


def normalise(text: str) -> tuple[str, ...]:
    """The words of `text` as matched: `split_words`, case-folded."""
    return tuple(word.casefold() for word in split_words(text))


@dataclass(frozen=True)
class Slot:
    """A gap in a template: closed (one of a list of values) or open (any 1..max_words words).

    Build one with `Slot.closed` or `Slot.open`. A closed slot's `values` are pairs of
    (normalised spoken words, canonical value), so "straight" can mean "ahead" and "anna"
    comes back as "Anna".
    """

    values: tuple[tuple[tuple[str, ...], str], ...] = ()
    max_words: int = 0

    @classmethod
    def closed(cls, values: Iterable[str] | Mapping[str, str]) -> Slot:
        """A slot accepting `values`; a mapping gives spoken form -> canonical value."""
        if isinstance(values, str):
            raise TypeError(f"slot values must be a list of strings, not the string {values!r}")
        pairs = values.items() if isinstance(values, Mapping) else ((v, v) for v in values)
        canonical_of: dict[tuple[str, ...], str] = {}
        for spoken, canonical in pairs:
            words = normalise(spoken)
            if not words:
                raise ValueError(f"slot value {spoken!r} contains no word")
            if canonical_of.setdefault(words, canonical) != canonical:
                raise ValueError(
                    f"slot value {spoken!r} would mean both "
                    f"{canonical_of[words]!r} and {canonical!r}"
                )
        # Longest first, so "anna maria" binds the whole name when "anna" alone would also do.
        ordered = sorted(canonical_of.items(), key=lambda item: -len(item[0]))
        return cls(values=tuple(ordered))

    @classmethod
    def open(cls, max_words: int = 3) -> Slot:
        """A slot accepting any 1..`max_words` words, returned as written."""
        if max_words < 1:
            raise ValueError(f"an open slot needs max_words >= 1, not {max_words}")
        return cls(max_words=max_words)

    @property
    def is_open(self) -> bool:
        return self.max_words > 0

    def to_jsgf(self, name: str) -> str | None:
        """This slot as a private JSGF rule, or None if JSGF cannot express it (open or empty)."""
        if self.is_open or not self.values:
            return None
        spoken = " | ".join(" ".join(words) for words, _ in self.values)
        return f"{jsgf_slot_rule(name)} = {spoken};"


def jsgf_slot_rule(name: str) -> str:
    """The JSGF rule reference standing for slot `name`."""
    return f"<slot_{name}>"


@dataclass(frozen=True)
class _Word:
    word: str


@dataclass(frozen=True)
class _SlotRef:
    name: str


@dataclass(frozen=True)
class _Seq:
    items: tuple[_Node, ...]


@dataclass(frozen=True)
class _Alt:
    options: tuple[_Node, ...]


@dataclass(frozen=True)
class _Opt:
    body: _Node


_Node = _Word | _SlotRef | _Seq | _Alt | _Opt
_Bindings = tuple[tuple[str, str], ...]

_TOKEN = re.compile(
    r"\s*(?:(?P<punct>[\[\]()|])|<(?P<slot>[^<>\s\[\]()|]*)>|(?P<word>[^\s\[\]()|<>]+)|(?P<bad>\S))"
)
_CLOSER = {"(": ")", "[": "]"}


class _Parser:
    """Recursive descent over the template's tokens; errors name the template and position."""

    def __init__(self, source: str, slot_names: Collection[str]):
        self.source = source
        self.slot_names = slot_names
        self.tokens: list[tuple[str, str, int]] = []
        for m in _TOKEN.finditer(source):
            kind = m.lastgroup
            if kind is not None:
                position = m.end() - len(m.group(0).lstrip())
                self.tokens.append((kind, m.group(kind), position))
        self.index = 0

    def error(self, what: str, position: int) -> ValueError:
        return ValueError(f"template {self.source!r}, position {position}: {what}")

    def peek(self) -> tuple[str, str, int] | None:
        return self.tokens[self.index] if self.index < len(self.tokens) else None

    def parse(self) -> _Node:
        if not self.tokens:
            raise self.error("the template is empty", 0)
        node = self.alternatives()
        token = self.peek()
        if token is not None:
            raise self.error(f"{token[1]!r} closes nothing", token[2])
        return node

    def alternatives(self) -> _Node:
        options = [self.sequence()]
        while (token := self.peek()) is not None and token[1] == "|" and token[0] == "punct":
            self.index += 1
            options.append(self.sequence())
        return options[0] if len(options) == 1 else _Alt(tuple(options))

    def sequence(self) -> _Node:
        items: list[_Node] = []
        while (token := self.peek()) is not None:
            kind, value, position = token
            if kind == "punct" and value in "|)]":
                break
            self.index += 1
            if kind == "punct":
                items.append(self.group(value, position))
            elif kind == "slot":
                items.append(self.slot(value, position))
            elif kind == "word":
                # A punctuation-only token ("," or "!") normalises to nothing, as in spoken text.
                items.extend(_Word(word) for word in normalise(value))
            else:
                raise self.error(f"{value!r} is not part of a slot like <name>", position)
        if not items:
            end = self.peek()
            raise self.error("empty alternative", end[2] if end else len(self.source))
        return items[0] if len(items) == 1 else _Seq(tuple(items))

    def group(self, opener: str, position: int) -> _Node:
        body = self.alternatives()
        token = self.peek()
        if token is None:
            raise self.error(f"{opener!r} is never closed", position)
        if token[1] != _CLOSER[opener]:
            raise self.error(
                f"{token[1]!r} cannot close {opener!r} from position {position}", token[2]
            )
        self.index += 1
        return _Opt(body) if opener == "[" else body

    def slot(self, name: str, position: int) -> _Node:
        if not name.isidentifier():
            raise self.error(f"<{name}> is not a valid slot name", position)
        if name not in self.slot_names:
            known = ", ".join(sorted(self.slot_names)) or "none"
            raise self.error(f"unknown slot <{name}> (known slots: {known})", position)
        return _SlotRef(name)


@dataclass(frozen=True)
class Template:
    """One parsed template. Slots are looked up by name at use, so new values need no re-parse."""

    source: str
    root: _Node

    @classmethod
    def parse(cls, source: str, slot_names: Collection[str]) -> Template:
        """Parse `source`; raises ValueError naming the template and position of any error."""
        return cls(source, _Parser(source, slot_names).parse())

    @classmethod
    def concat(cls, *templates: Template) -> Template:
        """The templates one after another, as one template."""
        return cls(" ".join(t.source for t in templates), _Seq(tuple(t.root for t in templates)))

    def match(self, words: Sequence[str], slots: Mapping[str, Slot]) -> dict[str, str] | None:
        """Slot values if the template accepts exactly `words` (as from `split_words`), else None.

        Where several readings fit, the first wins: alternatives in written order, optional
        parts present before absent, closed slot values longest first, open slots shortest.
        """
        folded = tuple(word.casefold() for word in words)
        for end, bindings in _matches(self.root, folded, tuple(words), 0, slots):
            if end == len(folded):
                return dict(bindings)
        return None

    def phrases(self, slots: Mapping[str, Slot]) -> list[str]:
        """Every phrase accepted, closed slots expanded, open slots shown as `<name>`."""
        return list(dict.fromkeys(" ".join(p) for p in _phrases(self.root, slots)))

    def to_jsgf(self, slots: Mapping[str, Slot]) -> str | None:
        """The template as a JSGF expansion; slots refer to the rules `Slot.to_jsgf` writes.

        Parts using an open or empty slot are left out, since a JSGF rule that can match
        nothing (<VOID>) makes pocketsphinx reject the whole grammar; None if nothing is left.
        """
        return _jsgf(self.root, slots) or None


def _matches(
    node: _Node,
    folded: tuple[str, ...],
    words: tuple[str, ...],
    i: int,
    slots: Mapping[str, Slot],
) -> Iterator[tuple[int, _Bindings]]:
    """Every (end, bindings) for `node` matching from word `i`, in order of preference."""
    match node:
        case _Word(word):
            if i < len(folded) and folded[i] == word:
                yield i + 1, ()
        case _SlotRef(name):
            slot = slots[name]
            if slot.is_open:
                # Shortest first, so a trailing "please" is left to the words after the slot.
                for n in range(1, min(slot.max_words, len(folded) - i) + 1):
                    yield i + n, ((name, " ".join(words[i : i + n])),)
            else:
                for spoken, canonical in slot.values:
                    if folded[i : i + len(spoken)] == spoken:
                        yield i + len(spoken), ((name, canonical),)
        case _Seq(items):
            yield from _matches_seq(items, folded, words, i, slots)
        case _Alt(options):
            for option in options:
                yield from _matches(option, folded, words, i, slots)
        case _Opt(body):
            yield from _matches(body, folded, words, i, slots)
            yield i, ()


def _matches_seq(
    items: tuple[_Node, ...],
    folded: tuple[str, ...],
    words: tuple[str, ...],
    i: int,
    slots: Mapping[str, Slot],
) -> Iterator[tuple[int, _Bindings]]:
    if not items:
        yield i, ()
        return
    for middle, first in _matches(items[0], folded, words, i, slots):
        for end, rest in _matches_seq(items[1:], folded, words, middle, slots):
            yield end, first + rest


def _phrases(node: _Node, slots: Mapping[str, Slot]) -> list[tuple[str, ...]]:
    match node:
        case _Word(word):
            return [(word,)]
        case _SlotRef(name):
            slot = slots[name]
            return [(f"<{name}>",)] if slot.is_open else [words for words, _ in slot.values]
        case _Seq(items):
            parts = [_phrases(item, slots) for item in items]
            return [sum(combo, ()) for combo in itertools.product(*parts)]
        case _Alt(options):
            return [p for option in options for p in _phrases(option, slots)]
        case _Opt(body):
            return [*_phrases(body, slots), ()]
    raise TypeError(node)


def _jsgf(node: _Node, slots: Mapping[str, Slot]) -> str | None:
    """The expansion of `node`; "" if only the empty phrase is left, None if nothing is."""
    match node:
        case _Word(word):
            return word
        case _SlotRef(name):
            return None if slots[name].to_jsgf(name) is None else jsgf_slot_rule(name)
        case _Seq(items):
            parts = [_jsgf(item, slots) for item in items]
            return None if None in parts else " ".join(part for part in parts if part)
        case _Alt(options):
            return _jsgf_choice(options, slots, "( ", " )")
        case _Opt(_Alt(options)):
            return _jsgf_choice(options, slots, "[ ", " ]") or ""
        case _Opt(body):
            expansion = _jsgf(body, slots)
            return f"[ {expansion} ]" if expansion else ""
    raise TypeError(node)


def _jsgf_choice(
    options: tuple[_Node, ...], slots: Mapping[str, Slot], opener: str, closer: str
) -> str | None:
    expansions = [e for option in options if (e := _jsgf(option, slots)) is not None]
    if not expansions:
        return None
    phrases = [e for e in expansions if e]
    if not phrases:
        return ""
    if len(phrases) < len(expansions):
        # An option reduced to nothing makes the whole choice optional.
        opener, closer = "[ ", " ]"
    return opener + " | ".join(phrases) + closer
