"""Text rules for steps, written once: normalizing a step, comparing two steps, the articles,
the plural ``s`` and how a capability verb is written.

The step guard (``localbt.generation.stepguard``), the candidate scorer and the evaluation's
measures all judge "is this the same step?" with these functions, so they cannot drift apart.
Identifiers made from text (job ids, KB entry ids, task ids, BehaviorTree.CPP leaf IDs) all come
from :func:`slug`.
"""

from __future__ import annotations

import difflib
import functools
import re
import unicodedata
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources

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


@functools.lru_cache(maxsize=1)
def imperative_verbs() -> frozenset[str]:
    """Words a procedure step may start with (``localbt/data/imperative_verbs.txt``): the
    knowledge base's check that every step is an imperative sentence."""
    text = resources.files("localbt").joinpath("data/imperative_verbs.txt").read_text("utf-8")
    return frozenset(w.strip() for w in text.splitlines() if w.strip() and not w.startswith("#"))


#: Words that end a step's object and start where it goes ("Attach the fan TO the board").
PREPOSITIONS = frozenset(
    "to on onto in into at from with under over above below behind inside beside between"
    " through off against along around near by for".split()
)
#: Words of a task that name the kind of work, not its subject ("Wheel ASSEMBLY", "MAKE toast").
GENERIC_TASK_WORDS = frozenset(
    "assembly assembling installation installing replacement replacing repair repairing making"
    " cleaning preparation preparing setup loading unloading packing handling maintenance task"
    " and or of for with in on the a an new old".split()
)


@dataclass(frozen=True)
class StepParts:
    """A step read as verb, object and where it goes, for near-repeat checks without a model."""

    verb: str
    object: tuple[str, ...]
    complement: tuple[str, ...]


def step_parts(step: str) -> StepParts:
    """``"Attach the legs to the birdhouse"`` -> verb ``attach``, object ``(leg,)``, complement
    ``("to", "birdhouse")``: the first word is the verb, the object runs to the first
    preposition, articles and plural ``s`` dropped (so "the legs" ~ "leg")."""
    words = _WORD.findall(step.lower())
    if not words:
        return StepParts("", (), ())
    verb, rest = words[0], words[1:]
    cut = next((i for i, w in enumerate(rest) if w in PREPOSITIONS), len(rest))
    obj = tuple(drop_plural_s(w) for w in rest[:cut] if w not in ARTICLES)
    comp = tuple(drop_plural_s(w) for w in rest[cut:] if w not in ARTICLES)
    return StepParts(verb, obj, comp)


def near_repeat(a: str, b: str, *, threshold: float = COPY_THRESHOLD) -> bool:
    """True when ``a`` says again what ``b`` said: nearly word for word, the same verb on the
    same object (one of them without a place: "Tighten the bolts" ~ "Tighten the bolts with a
    wrench"), or another verb for the same object going to the same place ("Attach the legs to
    the birdhouse" ~ "Screw the legs to the birdhouse"). "Pick the cup" and "Place the cup on
    the tray", or "Place the cup under the spout" and "Place the cup on the tray", are not."""
    if step_similarity(a, b) >= threshold:
        return True
    pa, pb = step_parts(a), step_parts(b)
    if not pa.object or pa.object != pb.object:
        return False
    if pa.verb == pb.verb:
        return not pa.complement or not pb.complement or pa.complement == pb.complement
    return bool(pa.complement) and pa.complement == pb.complement


def restates(step: str, task: str, *, threshold: float = COPY_THRESHOLD) -> bool:
    """True when ``step`` says the whole ``task`` again: nearly the same words (difflib ratio at
    least ``threshold``) and the same verb, a noun of work read as its verb ("Empty the trash
    bin" ~ "Empty the trash bins"; "Assemble the chair" ~ "Assemble an Adirondack chair"). A
    step that does something else to what the task works on is part of it, however alike the
    words: "Pick up the panels" is no restatement of "Unpack the panels"."""
    if step_similarity(step, task) < threshold:
        return False
    verb, task_verb = task_key(step)[:1], task_key(task)[:1]
    return bool(verb) and verb == task_verb


_ES_PLURAL = re.compile(r"^(.{2,}(?:sh|ch|x|ss))e$")  # "dishes" is "dishe" after drop_plural_s
#: Nouns of work whose verb the suffix rules of ``verb_of_noun`` cannot find.
_WORK_NOUNS: dict[str, str] = {"assembly": "assemble", "maintenance": "maintain", "setup": "set up"}


def near_repeat_rate(steps: Sequence[str]) -> float:
    """Share of steps that say again what an earlier step said, word for word or by meaning
    (``near_repeat``); 0 for no steps."""
    if not steps:
        return 0.0
    hits = sum(1 for i, s in enumerate(steps) if any(near_repeat(s, e) for e in steps[:i]))
    return hits / len(steps)


def verb_of_noun(word: str) -> str | None:
    """The verb a noun of work names ("installation" -> install, "replacement" -> replace,
    "cleaning" -> clean, "repair" -> repair), confirmed by the imperative-verb list; else None."""
    if word in _WORK_NOUNS:
        return _WORK_NOUNS[word]
    verbs = imperative_verbs()
    candidates = [word]
    for suffix, cuts in (
        ("ing", (3, 4)),
        ("ation", (5,)),
        ("ion", (3,)),
        ("ment", (4,)),
        ("al", (2,)),
    ):
        if word.endswith(suffix) and len(word) > len(suffix) + 2:
            for cut in cuts:
                stem = word[:-cut]
                candidates += [stem, stem + "e"]
    for candidate in candidates:
        if candidate in verbs:
            return candidate
    return None


def task_key(core: str) -> tuple[str, ...]:
    """What a task does, in one word order: "Desktop assembly" and "Assemble a desktop" are both
    ``("assemble", "desktop")``, "Dish washing" and "Wash the dishes" ``("wash", "dish")``.
    Words as ``normalize_step`` gives them (and "-shes", "-ches", "-xes", "-sses" plurals folded
    too); a task ending with a noun of work (``verb_of_noun``) has that verb moved to the front
    when it does not start with a verb, or starts with one but reads as a noun phrase: no
    article, and a noun of work ending in -ing/-ion/-ment ("Plant watering", "Light bulb
    replacement"). After the first word the words are sorted and "of" dropped, so that "Prepare
    a bottle of baby formula" is "Prepare a baby formula bottle"."""
    words = tuple(_ES_PLURAL.sub(r"\1", w) for w in normalize_step(core))
    if len(words) < 2:
        return words
    verb = verb_of_noun(words[-1])
    if verb is not None and words[0] in imperative_verbs():
        has_article = any(w in ARTICLES for w in _WORD.findall(core.lower()))
        if has_article or not words[-1].endswith(("ing", "ion", "ment")):
            verb = None
    if verb is not None:
        words = (*verb.split(), *words[:-1])
    return (words[0], *sorted(w for w in words[1:] if w != "of"))


def subject_words(task: str) -> frozenset[str]:
    """The words of a task's core that name what it works on ("Wheel assembly" -> {wheel}):
    verbs and words for the kind of work left out, plural ``s`` dropped."""
    words = _WORD.findall(task.lower())
    verbs = imperative_verbs()
    return frozenset(
        drop_plural_s(w)
        for w in words
        if w not in GENERIC_TASK_WORDS
        and w not in PREPOSITIONS
        and w not in verbs
        and not w.isdigit()
    )


def finished_words(text: str) -> str:
    """The part of an unfinished ``text`` that later characters cannot change word by word: up
    to the end of its last word that something other than a letter or digit follows ("Attach
    the legs to the b" -> "Attach the legs to the"; "Attach" -> "")."""
    lowered = text.lower()
    if len(lowered) != len(text):  # a character whose lowercase is longer ("İ")
        text = lowered
    ends = [m.end() for m in _WORD.finditer(lowered) if m.end() < len(lowered)]
    return text[: ends[-1]] if ends else ""


def step_words(step: str) -> frozenset[str]:
    """The lowercase words of a step, plural ``s`` dropped (to test for a subject's words)."""
    return frozenset(drop_plural_s(w) for w in _WORD.findall(step.lower()))
