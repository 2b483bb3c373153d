"""Grounding a step: read it into verb, object and extra specification, and test the verb.

Steps are short imperatives ("Move robot arm to desired location"), so hand-written rules read
them well: the verb is the first word (after adverbs such as "Carefully"), a particle that
follows it makes a phrasal verb ("Pick up", "Plug in", "Put ... down"), the object runs up to
the first preposition, and the extra specification is a goal or purpose phrase ("to desired
location" after a motion verb, "for stability", "until it clicks", "to secure it"). A
prepositional phrase that is an argument of the action ("on the table", "with a screwdriver")
is kept apart as the ``complement``: it is not a condition. spaCy's small English pipeline was
measured against these rules on ``tests/data/ground_steps.tsv`` and lost (it tags bare
imperatives such as "Move robot arm" as nouns); see docs/construction.md.

The primitive test is the paper's angular similarity ``1 - 2*arccos(cos)/pi`` between encoder
embeddings of the step's verb and each verb of the robot's list L; a verb whose head word is in
L is primitive outright (the similarity of a word with itself is 1).
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING

from localbt.construction.capabilities import RobotProfile, default_profile
from localbt.encoder import get_encoder
from localbt.errors import UsageError
from localbt.text import ARTICLES, drop_plural_s

if TYPE_CHECKING:
    import numpy as np

#: Words that may stand before the verb of an imperative and are skipped.
_LEADING = frozenset(
    "then next first finally now carefully gently slowly quickly please also again firmly "
    "securely properly manually lastly afterwards subsequently simply just".split()
)
_DETERMINERS = ARTICLES | frozenset("this that these those its their all any each every some".split())
#: Particles that after a verb are (almost) never a preposition opening a locative phrase.
_PURE_PARTICLES = frozenset("up down off out away back around apart together".split())
#: Particles that make a phrasal verb only with these verbs ("plug in", not "place in").
_PHRASAL_IN_ON_OVER = frozenset(
    {
        ("plug", "in"),
        ("put", "in"),
        ("push", "in"),
        ("screw", "in"),
        ("fill", "in"),
        ("log", "in"),
        ("put", "on"),
        ("turn", "on"),
        ("switch", "on"),
        ("power", "on"),
        ("try", "on"),
        ("hand", "over"),
        ("turn", "over"),
        ("flip", "over"),
        ("roll", "over"),
        ("let", "go"),
    }
)
#: Prepositions that open an argument of the action (kept as the complement).
_COMPLEMENT_PREPS = frozenset(
    "on onto in into inside at from with using under over beside near through between against "
    "toward towards by behind above below across along off of within around via to for".split()
)
#: Verbs whose "to <place or value>" is a goal to reach, hence extra specification.
MOTION_VERBS = frozenset(
    "move go bring carry transport transfer drive navigate travel return slide lift lower raise "
    "rotate turn spin push pull drag roll shift relocate reposition position adjust set heat cool "
    "warm increase decrease reduce advance steer walk run fly drop tilt twist bend".split()
)
#: Verbs whose "for ..." is their argument ("wait for", "check for"), not a purpose.
_FOR_ARGUMENT_VERBS = frozenset(
    "wait search look check inspect examine ask prepare scan test listen call".split()
)
#: Multi-word markers of extra specification, longest first; they open the extra at any verb.
_PURPOSE_MARKERS: tuple[tuple[str, ...], ...] = (
    ("in", "order", "to"),
    ("so", "that"),
    ("to", "ensure"),
    ("to", "make", "sure"),
    ("making", "sure"),
    ("ensuring",),
    ("until",),
    ("till",),
    ("for",),
)
#: Extra verbs for recognizing an infinitive of purpose ("to secure it"), beside the labeled set.
_EXTRA_VERBS = frozenset(
    "secure hold keep prevent allow avoid protect support ensure make get expose access reach "
    "free release fix stabilize complete finish begin start remove enable improve fit seat engage "
    "cover match face point".split()
)


@dataclass(frozen=True)
class GroundedStep:
    """A step read into its parts.

    "Move robot arm to desired location" has the ``verb`` "move" (lowercase; a phrasal verb's
    words joined by a space, "pick up"), the ``object`` "robot arm" and the ``extra``
    specification "to desired location" (a goal or purpose: ``localbt.construction.conditions``
    makes it a Condition). A prepositional argument of the action ("on the table") is the
    ``complement``, never a condition. ``text``: the step without list marker and punctuation
    at its end.
    """

    verb: str
    object: str
    extra: str | None = None
    complement: str | None = None
    text: str = ""

    @property
    def head(self) -> str:
        """The verb's first word ("pick" for "pick up")."""
        return self.verb.split(" ", 1)[0]


@functools.lru_cache(maxsize=1)
def labeled_verbs() -> tuple[tuple[str, bool], ...]:
    """The shipped labeled set: (verb or verb phrase, primitive for the default L)."""
    text = resources.files("localbt").joinpath("data/verbs_labeled.tsv").read_text("utf-8")
    rows: list[tuple[str, bool]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.startswith("#") or line.startswith("verb\t"):
            continue
        parts = line.split("\t")
        if len(parts) != 2 or parts[1].strip() not in ("0", "1"):
            raise UsageError(f"verbs_labeled.tsv:{lineno}: expected 'verb<TAB>0|1', got {line!r}")
        rows.append((parts[0].strip(), parts[1].strip() == "1"))
    return tuple(rows)


@functools.lru_cache(maxsize=1)
def verb_lexicon() -> frozenset[str]:
    """Single-word verbs localbt knows (for lemmas and infinitives of purpose)."""
    words = {v.split(" ", 1)[0] for v, _ in labeled_verbs()}
    return frozenset(words | _EXTRA_VERBS)


def lemma(word: str) -> str:
    """Base form of a verb as written in a step ("Places" -> "place", "Picking" -> "pick")."""
    w = word.lower()
    lex = verb_lexicon()
    if w in lex:
        return w
    candidates: list[str] = []
    if w.endswith("ies"):
        candidates.append(w[:-3] + "y")
    if w.endswith("es"):
        candidates.append(w[:-2])
    if (singular := drop_plural_s(w, min_length=1)) != w:
        candidates.append(singular)
    if w.endswith("ing"):
        stem = w[:-3]
        candidates += [stem, stem + "e"]
        if len(stem) > 2 and stem[-1] == stem[-2]:
            candidates.append(stem[:-1])
    if w.endswith("ed"):
        stem = w[:-2]
        candidates += [stem, w[:-1]]
        if len(stem) > 2 and stem[-1] == stem[-2]:
            candidates.append(stem[:-1])
    for c in candidates:
        if c in lex:
            return c
    return w


#: A step's words: words with inner apostrophes or hyphens, numbers, or single other characters.
_WORD_RE = re.compile(r"[A-Za-z][A-Za-z'-]*|\d+(?:[.,]\d+)?%?|\S")
#: A list marker or step number in front of a step ("Step 2.", "3)", "-").
_STEP_PREFIX_RE = re.compile(r"^\s*(?:step\s*\d+\s*[.:)]|\d+\s*[.:)]|[-*•])\s*", re.IGNORECASE)


def _clean(text: str) -> str:
    text = _STEP_PREFIX_RE.sub("", text.strip())
    return text.strip().rstrip(";.,:!").strip()


def _match(words: list[str], i: int, marker: tuple[str, ...]) -> bool:
    return tuple(w.lower() for w in words[i : i + len(marker)]) == marker


def ground_step(text: str) -> GroundedStep:
    """Read one step into verb, object, extra specification and complement."""
    cleaned = _clean(text)
    words = [w for w in _WORD_RE.findall(cleaned) if w not in {",", ";", "."}]
    if not words:
        raise UsageError(f"step {text!r} has no words to read a verb from")
    i = 0
    while i < len(words) - 1 and words[i].lower() in _LEADING:
        i += 1
    # A declarative step ("The robot picks the cup"): take the first known verb.
    if words[i].lower() in _DETERMINERS or words[i].lower() == "robot":
        for j in range(i + 1, len(words)):
            if lemma(words[j]) in verb_lexicon() and words[j].lower() not in _DETERMINERS:
                i = j
                break
    verb = lemma(words[i])
    rest = words[i + 1 :]
    if rest:
        first = rest[0].lower()
        if first in _PURE_PARTICLES or (verb, first) in _PHRASAL_IN_ON_OVER:
            verb, rest = f"{verb} {first}", rest[1:]
    extra_at = _find_extra(verb, rest)
    body, extra = rest[:extra_at], rest[extra_at:]
    comp_at = next(
        (k for k, w in enumerate(body) if w.lower() in _COMPLEMENT_PREPS), len(body)
    )
    obj, complement = body[:comp_at], body[comp_at:]
    # A separated particle: "Pick the cup up", "Put the box down".
    if " " not in verb and obj and obj[-1].lower() in _PURE_PARTICLES and len(obj) > 1:
        verb, obj = f"{verb} {obj[-1].lower()}", obj[:-1]
    return GroundedStep(
        verb=verb,
        object=" ".join(obj),
        extra=" ".join(extra) or None,
        complement=" ".join(complement) or None,
        text=cleaned,
    )


def _find_extra(verb: str, rest: list[str]) -> int:
    """Index in ``rest`` where the extra specification starts (``len(rest)`` if none)."""
    head = verb.split(" ", 1)[0]
    lex = verb_lexicon()
    for_argument = False
    for k, w in enumerate(rest):
        lw = w.lower()
        for marker in _PURPOSE_MARKERS:
            if _match(rest, k, marker):
                if marker == ("for",) and (head in _FOR_ARGUMENT_VERBS or k == 0):
                    for_argument = True  # "Wait for the coffee to brew": all one argument
                    break
                return k
        if lw == "to" and k + 1 < len(rest) and not for_argument:
            nxt = rest[k + 1].lower()
            if nxt in lex and nxt not in _DETERMINERS:
                return k  # infinitive of purpose: "to secure it"
            if head in MOTION_VERBS:
                return k  # goal of a motion: "to desired location"
    return len(rest)


# --- the primitive test -----------------------------------------------------------------------


def angular_similarity(cos: float) -> float:
    """The paper's Sim = 1 - 2*arccos(cos)/pi, in [-1, 1]."""
    return 1.0 - 2.0 * math.acos(max(-1.0, min(1.0, cos))) / math.pi


#: Verb encodings: name -> (template the verb is put in, subtract the template's own meaning?).
#: "-delta" encodings subtract the embedding of the template filled with a neutral verb ("do"),
#: so that what is compared is what the verb adds to the sentence; a bare verb is a poor input
#: for a sentence encoder. The shipped choice is the calibration table of docs/construction.md.
VERB_ENCODINGS: dict[str, tuple[str, bool]] = {
    "bare": ("{}", False),
    "infinitive": ("to {}", False),
    "carrier": ("The robot will {} the object.", False),
    "carrier-delta": ("The robot will {} the object.", True),
    "imperative-delta": ("{} the object", True),
    "must-delta": ("The robot must {} the item now.", True),
}
NEUTRAL_VERB = "do"


def encode_verb(verb: str, encoding: str) -> str:
    """The encoder input for a verb under one of ``VERB_ENCODINGS``."""
    try:
        template, _ = VERB_ENCODINGS[encoding]
    except KeyError:
        raise UsageError(f"unknown verb encoding {encoding!r}") from None
    return template.format(verb)


def verb_vectors(verbs: list[str], encoding: str) -> np.ndarray:
    """Unit vectors (float64) for ``verbs`` under ``encoding``."""
    import numpy as np

    enc = get_encoder()
    vecs = enc.encode([encode_verb(v, encoding) for v in verbs]).astype(np.float64)
    template, delta = VERB_ENCODINGS[encoding]
    if delta:
        vecs = vecs - enc.encode([template.format(NEUTRAL_VERB)])[0].astype(np.float64)
        norms = np.linalg.norm(vecs, axis=1, keepdims=True)
        vecs = vecs / np.where(norms == 0.0, 1.0, norms)
    return vecs


def similarities(verbs: list[str], capability: tuple[str, ...], encoding: str) -> np.ndarray:
    """(len(verbs), len(capability)) angular similarities under ``encoding``."""
    import numpy as np

    a = verb_vectors(verbs, encoding)
    b = verb_vectors(list(capability), encoding)
    cos = np.clip(a @ b.T, -1.0, 1.0)
    return 1.0 - 2.0 * np.arccos(cos) / np.pi


def prime(verbs: list[str], profile: RobotProfile | None = None) -> None:
    """Embed many verbs in one encoder batch, so that the ``best_match`` calls that follow hit
    the encoder's cache instead of running one forward pass per verb."""
    profile = profile or default_profile()
    todo = [v for v in dict.fromkeys(verbs) if v not in profile.verbs]
    if todo:
        verb_vectors(todo + list(profile.verbs), profile.encoding)


def best_match(verb: str, profile: RobotProfile | None = None) -> tuple[str, float]:
    """The capability verb closest to ``verb`` and its angular similarity."""
    profile = profile or default_profile()
    head = verb.split(" ", 1)[0]
    if verb in profile.verbs:
        return verb, 1.0
    if head in profile.verbs:
        return head, 1.0
    sims = similarities([verb], profile.verbs, profile.encoding)[0]
    k = int(sims.argmax())
    return profile.verbs[k], round(float(sims[k]), 6)


def is_primitive(verb: str, profile: RobotProfile | None = None) -> tuple[bool, float]:
    """(primitive?, best similarity): primitive when some verb of L reaches the threshold."""
    profile = profile or default_profile()
    _, score = best_match(verb, profile)
    return score >= profile.threshold, score
