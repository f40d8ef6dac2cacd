"""People's names: what a new name may be, and when two names would be shown the same.

Names are NFKC-normalised, so a full-width "ＡＮＮＡ" or a ligature is the plain name it
looks like, and a name's letters must come from one script (or from a combination one
writing system uses, as Japanese mixes Han and kana), since a Cyrillic "а" in a Latin
"Anna" is invisible. Two names look alike when their skeletons (in the spirit of Unicode
TR39: look-alike letters of other scripts mapped to Latin ones, case ignored) are equal;
`FaceDB` refuses a new name that looks like a known one. Digits are no part of a name, so
0/O and 1/l are not folded.
"""

from __future__ import annotations

import re
import unicodedata

MAX_NAME = 40
_NAME = re.compile(r"^[^\W\d_]+(?:[ '\-][^\W\d_]+|[' \-])*$")

# The first word of a letter's Unicode name is its script, but for these.
_SCRIPT_OF_WORD = {"CJK": "Han", "IDEOGRAPHIC": "Han", "KATAKANA-HIRAGANA": "Katakana"}
_NO_SCRIPT = {"MODIFIER"}  # ʻ ʼ: written with several scripts
# TR39's "highly restrictive" combinations: the scripts one writing system mixes.
_MIXES = (
    {"Latin", "Han", "Hiragana", "Katakana"},
    {"Latin", "Han", "Bopomofo"},
    {"Latin", "Han", "Hangul"},
)

# Letters of other scripts that look like a Latin one (after TR39's confusables.txt):
# each script's letters, then the Latin letters they look like.
_CYRILLIC = ("АВЕЅІЈКМНОРСТХУҮԚԜаеіјѕорсухһԁԛԝпг", "ABESIJKMHOPCTXYYQWaeijsopcyxhdqwnr")
_GREEK = ("ΑΒΕΖΗΙΚΜΝΟΡΤΥΧαγιηνορυ", "ABEZHIKMNOPTYXayinvopu")
_LOOK_ALIKE = str.maketrans(_CYRILLIC[0] + _GREEK[0], _CYRILLIC[1] + _GREEK[1])


class FaceDBError(ValueError):
    """A name, person or database file the face database cannot use; the message names it."""


def validate_name(name: str) -> str:
    """A new person's name, stripped and NFKC-normalised; FaceDBError if it cannot be one."""
    clean = checked_name(name, "NFKC")
    scripts = _scripts(clean)
    if len(scripts) > 1 and not any(scripts <= mix for mix in _MIXES):
        *others, last = sorted(scripts)
        raise FaceDBError(f"name {clean!r} mixes {', '.join(others)} and {last} letters")
    return clean


def checked_name(name: str, form: str) -> str:
    """`name` stripped and normalised to `form` ("NFKC"; "NFC" as older versions stored
    names), if it is text of letters, spaces, hyphens and apostrophes; else FaceDBError."""
    if not isinstance(name, str):
        raise FaceDBError(f"name {name!r}: must be text")
    if any(unicodedata.category(c).startswith("C") for c in name):
        raise FaceDBError(f"name {name!r}: control characters are not allowed")
    clean = unicodedata.normalize(form, name).strip(" ")
    if not clean:
        raise FaceDBError("name '': a name needs at least one letter")
    if len(clean) > MAX_NAME:
        raise FaceDBError(f"name {clean!r}: longer than {MAX_NAME} characters")
    if not _NAME.match(clean):
        raise FaceDBError(
            f"name {clean!r}: only letters, spaces, hyphens and apostrophes are allowed"
        )
    return clean


def _scripts(name: str) -> set[str]:
    scripts = set()
    for c in name:
        if unicodedata.category(c).startswith("L"):  # marks and spaces belong to no script
            word = unicodedata.name(c, "").split(" ")[0]
            if word and word not in _NO_SCRIPT:
                scripts.add(_SCRIPT_OF_WORD.get(word, word.title()))
    return scripts


def key(name: str) -> str:
    """What makes two names the same name: compatibility forms and case ignored."""
    return unicodedata.normalize("NFKC", unicodedata.normalize("NFKC", name).casefold())


def skeleton(name: str) -> str:
    """What a name looks like: look-alike letters as Latin ones, case and space runs ignored."""
    decomposed = unicodedata.normalize("NFD", unicodedata.normalize("NFKC", name))
    shown = unicodedata.normalize("NFC", decomposed.translate(_LOOK_ALIKE))
    return " ".join(shown.casefold().split())
