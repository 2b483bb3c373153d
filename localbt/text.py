"""Text rules for steps, written once: normalizing a step, comparing two steps, the articles,
the plural ``s`` and how a capability verb is written.

The step guard (``localbt.generation.stepguard``), the candidate scorer and the evaluation's
measures all judge "is this the same step?" with these functions, so they cannot drift apart.
Identifiers made from text (job ids, KB entry ids, task ids, BehaviorTree.CPP leaf IDs) all come
from :func:`slug`.
"""

from __future__ import annotations

import difflib
import re
import unicodedata

#: Normalized word-sequence similarity at or above which two steps are "nearly word for word".
COPY_THRESHOLD = 0.8

#: The articles every step comparison drops ("Lift the car" ~ "Lift car").
ARTICLES = frozenset({"the", "a", "an"})
_WORD = re.compile(r"[a-z0-9]+")
#: A capability verb as a robot profile, ``--verbs`` or a grammar's whitelist writes it:
#: lowercase words, phrasal verbs allowed ("pick", "pick up").
_VERB_NAME = re.compile(r"^[a-z][a-z-]*( [a-z][a-z-]*)*$")
_ASCII_WORD = re.compile(r"[A-Za-z0-9]+")


def normalize_step(text: str, *, fold_plurals: bool = True) -> tuple[str, ...]:
    """Lowercase words (letters and digits) without articles, a trailing plural ``s`` stripped
    (screws ~ screw). ``fold_plurals=False`` keeps plurals: construction's step keys
    (``localbt.construction.expansion.normalize``) have always told "screws" from "screw"."""
    words = []
    for w in _WORD.findall(text.lower()):
        if w in ARTICLES:
            continue
        words.append(drop_plural_s(w) if fold_plurals else w)
    return tuple(words)


def drop_plural_s(word: str, *, min_length: int = 4) -> str:
    """``word`` without a trailing plural (or third-person) ``s``: "screws" -> "screw".

    Words ending in "ss" ("glass") and words shorter than ``min_length`` ("its", "bus") keep it.
    The verb lemmatizer passes ``min_length=1``: it only proposes a base form that its lexicon
    must then confirm, so there short words lose the ``s`` too and the lexicon decides."""
    if len(word) >= min_length and word.endswith("s") and not word.endswith("ss"):
        return word[:-1]
    return word


def is_verb_name(text: str) -> bool:
    """True when ``text`` is written as a capability verb: lowercase words ("pick up")."""
    return _VERB_NAME.match(text) is not None


def step_similarity(a: str, b: str) -> float:
    """Word-sequence similarity of two normalized steps, 0..1 (difflib ratio 2*M/T)."""
    wa, wb = normalize_step(a), normalize_step(b)
    if not wa and not wb:
        return 1.0
    return difflib.SequenceMatcher(None, wa, wb, autojunk=False).ratio()


def slug(
    text: str,
    limit: int | None = 40,
    *,
    sep: str = "-",
    camel: bool = False,
    whole_words: bool = True,
    fold_accents: bool = True,
    empty: str = "task",
) -> str:
    """An identifier of the ASCII letter-and-digit runs of ``text``: ids, file names, node IDs.

    Every id localbt derives from text goes through here, each caller naming its own rule:
    ``fold_accents`` first drops accents (NFKD, "Café" -> "Cafe"; without it an accented letter
    splits words). Words are lowercased, or with ``camel`` get a capital first letter and keep
    their inner capitals; ``sep`` joins them. ``limit`` bounds the length at a word boundary
    (``whole_words``) or by cutting (then a trailing ``sep`` is dropped). A text with no letter
    or digit gives ``empty``.
    """
    if fold_accents:
        text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    words = [w[0].upper() + w[1:] if camel else w.lower() for w in _ASCII_WORD.findall(text)]
    if limit is None:
        out = sep.join(words)
    elif whole_words:
        out = ""
        for word in words:
            candidate = f"{out}{sep}{word}" if out else word
            if len(candidate) > limit:
                break
            out = candidate
    else:
        out = sep.join(words)[:limit]
        if sep:
            out = out.strip(sep)
    return out or empty
