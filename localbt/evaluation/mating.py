"""Part-mating operations in assembly steps: the N_mate measure of the paper (section 4.4).

The paper counts "part-mating operations" (after NIST's assembly taxonomy) without saying how.
Its two sources fix the convention: the wheel source has exactly 1 ("Align wheel with wheel hub")
and the desktop source 5 (the CPU, CPU fan, RAM, graphics card and hard drive joined to the
motherboard), so steps that only drive fasteners ("Insert screws", "Fasten screws", "Secure the
RAM with screws") are *fastening*, not mating, and handling steps (pick, move, place, approach,
lift) are not mating either.

A step is classified by hand-written rules over its words (no model, so it is fast, exact and
explainable):

1. The verb is the first word (two words for phrasal verbs: "plug in", "press fit", "snap on").
   The object is the words up to the first preposition; the complement is the preposition and
   the words after it.
2. **Join verbs** (attach, connect, mount, install, insert, plug, fit, press-fit, snap, join,
   mate, couple, dock, seat, slot, reattach, hook up) are mating when the object is a part: not
   a fastener (screws, bolts, nuts, rivets, ...) and not something non-physical (software,
   drivers, ...). "Insert screws" is fastening; "Insert the lens into the housing" is mating.
3. **Align** is mating when it aligns a part *with/to/onto/into* another part (the paper's
   "Align wheel with wheel hub").
4. **Fastening verbs** (screw, bolt, fasten, secure, tighten, rivet, weld, glue, solder, clamp,
   nail, snap-fit) are mating only when they join a part *to/onto/into/on* another part ("Bolt
   the leg to the tabletop"); "Secure the CPU with screws" and "Tighten the bolts" are not.
5. **Insertion moves** (slide, press, push, thread, lower) are mating when they move a part
   *into/onto* another part ("Press the bearing into the housing").
6. Everything else is not mating: handling (pick, place, put, move, lift, approach), taking
   apart (remove, detach, disconnect, unplug, unscrew), inspecting, testing, cleaning.

Checked against 60 hand-labelled steps in ``tests/data/mating_labels.tsv`` (see
``docs/evaluation.md`` for the agreement figures).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

JOIN_VERBS: frozenset[str] = frozenset(
    {
        "attach",
        "reattach",
        "connect",
        "reconnect",
        "mount",
        "install",
        "insert",
        "plug",
        "plug in",
        "fit",
        "press fit",
        "press-fit",
        "snap",
        "snap on",
        "join",
        "mate",
        "couple",
        "dock",
        "seat",
        "slot",
        "hook up",
        "assemble",
    }
)
ALIGN_VERBS: frozenset[str] = frozenset({"align"})
FASTEN_VERBS: frozenset[str] = frozenset(
    {
        "screw",
        "bolt",
        "fasten",
        "secure",
        "tighten",
        "rivet",
        "weld",
        "glue",
        "solder",
        "clamp",
        "nail",
        "snap-fit",
        "staple",
    }
)
INSERTION_MOVES: frozenset[str] = frozenset({"slide", "press", "push", "thread", "lower"})

#: Words that make a two-word verb when they follow the first word.
PARTICLES: frozenset[str] = frozenset({"in", "on", "up", "fit"})
PHRASAL: frozenset[str] = frozenset({"plug in", "snap on", "hook up", "press fit"})

FASTENERS: frozenset[str] = frozenset(
    {
        "screw",
        "screws",
        "bolt",
        "bolts",
        "nut",
        "nuts",
        "rivet",
        "rivets",
        "washer",
        "washers",
        "nail",
        "nails",
        "staple",
        "staples",
        "dowel",
        "dowels",
        "fastener",
        "fasteners",
        "clip",
        "clips",
        "pin",
        "pins",
        "cam",
        "lock",
        "locks",
        "zip",
        "tie",
        "ties",
    }
)
NON_PHYSICAL: frozenset[str] = frozenset(
    {
        "software",
        "driver",
        "drivers",
        "firmware",
        "update",
        "updates",
        "program",
        "system",
        "app",
        "application",
        "power",
        "it",
        "them",
    }
)
PREPOSITIONS: frozenset[str] = frozenset(
    {
        "to",
        "into",
        "onto",
        "on",
        "in",
        "with",
        "at",
        "from",
        "inside",
        "over",
        "under",
        "through",
        "against",
        "using",
        "by",
        "for",
        "until",
        "and",
    }
)
JOINING_PREPS: frozenset[str] = frozenset({"to", "into", "onto", "on", "in", "inside", "with"})
ARTICLES: frozenset[str] = frozenset({"the", "a", "an", "all", "each", "both", "its", "their"})

_WORD = re.compile(r"[a-z][a-z'-]*")


@dataclass(frozen=True)
class MatingCall:
    """Why a step was (not) counted: the verb, object and complement the rules saw."""

    step: str
    verb: str
    object: tuple[str, ...]
    preposition: str | None
    complement: tuple[str, ...]
    mating: bool
    rule: str


def _split(step: str) -> tuple[str, tuple[str, ...], str | None, tuple[str, ...]]:
    words = _WORD.findall(step.lower())
    if words and words[0] in {"then", "now", "carefully", "firmly", "gently"}:
        words = words[1:]
    if not words:
        return "", (), None, ()
    verb = words[0]
    rest = words[1:]
    if rest and f"{verb} {rest[0]}" in PHRASAL:
        verb = f"{verb} {rest[0]}"
        rest = rest[1:]
    obj: list[str] = []
    prep: str | None = None
    complement: list[str] = []
    for i, w in enumerate(rest):
        if w in PREPOSITIONS and obj:
            prep = w
            complement = [x for x in rest[i + 1 :] if x not in ARTICLES]
            break
        if w not in ARTICLES:
            obj.append(w)
    return verb, tuple(obj), prep, tuple(complement)


def _is_part(words: tuple[str, ...]) -> bool:
    """A physical part: named, and its head noun is no fastener or non-physical thing."""
    if not words:
        return False
    head = words[-1]
    return head not in FASTENERS and head not in NON_PHYSICAL


def classify(step: str) -> MatingCall:
    """Apply the rules of this module to one step text."""
    verb, obj, prep, comp = _split(step)

    def call(mating: bool, rule: str) -> MatingCall:
        return MatingCall(step, verb, obj, prep, comp, mating, rule)

    joined_to_part = prep in JOINING_PREPS and _is_part(comp) and prep != "with"
    if verb in JOIN_VERBS:
        if verb == "assemble":
            return call(_is_part(obj) and joined_to_part, "assemble needs a part joined to a part")
        return call(_is_part(obj), "join verb with a part object")
    if verb in ALIGN_VERBS:
        ok = _is_part(obj) and prep in JOINING_PREPS and _is_part(comp)
        return call(ok, "align a part with a part")
    if verb in FASTEN_VERBS:
        return call(_is_part(obj) and joined_to_part, "fastening joins a part to a part")
    if verb in INSERTION_MOVES:
        ok = _is_part(obj) and prep in {"into", "onto"} and _is_part(comp)
        return call(ok, "insertion move of a part into/onto a part")
    return call(False, "not a mating verb")


def is_mating(step: str) -> bool:
    """True when ``step`` is a part-mating operation by the rules above."""
    return classify(step).mating


def count_mating(steps: list[str] | tuple[str, ...]) -> int:
    return sum(1 for s in steps if is_mating(s))
