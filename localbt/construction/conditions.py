"""Fallback + Condition insertion for steps with extra specification (paper section 3.2).

A step such as "Move robot arm to desired location" carries, beyond its verb and object, a goal
("to desired location"). The paper puts a Fallback above the step whose left child is a
Condition phrased as an "if ..." statement ("if reaches desired location"): when the condition
already holds the Fallback succeeds without acting, otherwise it runs the action. The phrasing
is made by rules from the extra specification that ``localbt.construction.grounding`` reads:

==========================  ===================================================
extra specification         condition
==========================  ===================================================
to desired location         if reaches desired location   (goal of a motion)
for stability               if stable                     (purpose noun -> adjective)
for 5 minutes               if 5 minutes elapsed          (duration)
until it clicks             if it clicks
to secure the CPU           if CPU secured                (infinitive of purpose)
to match the box            if matches box                (state verbs)
so that it seals            if it seals
==========================  ===================================================
"""

from __future__ import annotations

import re

from localbt.construction.grounding import GroundedStep, ground_step, verb_lexicon
from localbt.text import ARTICLES
from localbt.tree import CONDITION, FALLBACK, Node, condition, fallback

_PRONOUNS = frozenset({"it", "them", "this", "that", "these", "those", "everything"})
_INTENSIFIERS = frozenset(
    "better proper extra maximum added more greater optimal improved full complete good "
    "best increased additional maximal".split()
)
_DURATION_UNITS = frozenset(
    "second seconds sec secs minute minutes min mins hour hours moment moments while".split()
)
#: Purpose nouns whose adjective or participle is not made by the suffix rules.
_ADJECTIVES: dict[str, str] = {
    "stability": "stable",
    "safety": "safe",
    "security": "secure",
    "support": "supported",
    "balance": "balanced",
    "strength": "strong",
    "access": "accessible",
    "grip": "gripped",
    "fit": "fitted",
    "drying": "dry",
    "storage": "stored",
    "warmth": "warm",
    "heat": "hot",
    "cleanliness": "clean",
    "hygiene": "clean",
    "flavor": "flavored",
    "flavour": "flavoured",
    "use": "ready for use",
    "shipping": "ready for shipping",
    "shipment": "ready for shipment",
    "serving": "ready for serving",
}
#: Verbs whose purpose infinitive names a state to check, kept in the present tense.
_STATE_VERBS = frozenset("match fit reach touch cover face contain point align".split())
_IRREGULAR_PARTICIPLES: dict[str, str] = {
    "hold": "held",
    "keep": "kept",
    "make": "made",
    "get": "got",
    "set": "set",
    "put": "put",
    "cut": "cut",
    "shut": "shut",
    "spin": "spun",
    "stick": "stuck",
    "bring": "brought",
    "leave": "left",
    "lay": "laid",
    "take": "taken",
    "stop": "stopped",
    "plug": "plugged",
    "drop": "dropped",
    "grip": "gripped",
    "trap": "trapped",
    "pin": "pinned",
    "wrap": "wrapped",
    "seat": "seated",
    "dry": "dried",
    "free": "freed",
    "see": "seen",
    "do": "done",
    "fit": "fitted",
    "lock": "locked",
}


def participle(verb: str) -> str:
    """Past participle of a base-form verb ("secure" -> "secured", "hold" -> "held")."""
    v = verb.lower()
    if v in _IRREGULAR_PARTICIPLES:
        return _IRREGULAR_PARTICIPLES[v]
    if v.endswith("e"):
        return v + "d"
    if len(v) > 1 and v.endswith("y") and v[-2] not in "aeiou":
        return v[:-1] + "ied"
    return v + "ed"


def third_person(verb: str) -> str:
    """Present third person singular ("match" -> "matches", "reach" -> "reaches")."""
    v = verb.lower()
    if re.search(r"(s|sh|ch|x|z)$", v):
        return v + "es"
    if len(v) > 1 and v.endswith("y") and v[-2] not in "aeiou":
        return v[:-1] + "ies"
    return v + "s"


def _strip_articles(words: list[str]) -> list[str]:
    return [w for w in words if w.lower() not in ARTICLES]


def _adjective(noun_words: list[str]) -> str:
    """"better cooling" -> "cooled", "stability" -> "stable"; unknown nouns -> "ready for ..."."""
    words = [w for w in _strip_articles(noun_words) if w.lower() not in _INTENSIFIERS]
    if not words:
        words = _strip_articles(noun_words)
    if len(words) == 1:
        n = words[0].lower()
        if n in _ADJECTIVES:
            return _ADJECTIVES[n]
        for suffix, repl in (
            ("ability", "able"),
            ("ibility", "ible"),
            ("ation", "ated"),
            ("ness", ""),
            ("ment", "ed"),
            ("ing", "ed"),
            ("ion", "ed"),
        ):
            if n.endswith(suffix) and len(n) - len(suffix) >= 3:
                stem = n[: -len(suffix)] + repl
                if suffix == "ness" and stem.endswith("i"):
                    stem = stem[:-1] + "y"  # "tidiness" -> "tidy"
                return stem
    return "ready for " + " ".join(words)


def _clause(words: list[str]) -> str:
    """A clause as a condition: leading "that" and leading articles dropped."""
    if words and words[0].lower() == "that":
        words = words[1:]
    while words and words[0].lower() in ARTICLES:
        words = words[1:]
    return " ".join(words)


def _infinitive(words: list[str]) -> str:
    """Words after "to": "secure the CPU" -> "CPU secured"; "match the box" -> "matches box"."""
    verb, rest = words[0].lower(), words[1:]
    obj = [w for w in _strip_articles(rest) if w.lower() not in _PRONOUNS]
    if verb in _STATE_VERBS:
        return " ".join([third_person(verb), *obj])
    if verb == "ensure":
        return _clause(rest)
    if verb in ("keep", "make", "leave", "get") and len(rest) >= 2 and rest[0].lower() in _PRONOUNS:
        return " ".join(rest[1:])  # "to keep it tidy" -> "tidy"
    if verb == "make" and [w.lower() for w in rest[:1]] == ["sure"]:
        return _clause(rest[1:])
    return " ".join([*obj, participle(verb)])


def condition_text(step: str | GroundedStep) -> str | None:
    """The paper's "if ..." Condition for a step, or ``None`` when it has no extra specification."""
    g = ground_step(step) if isinstance(step, str) else step
    if not g.extra:
        return None
    words = g.extra.split()
    first = words[0].lower()
    rest = words[1:]
    lowered = [w.lower() for w in words]
    if lowered[:3] == ["in", "order", "to"] and len(words) > 3:
        body = _infinitive(words[3:])
    elif lowered[:2] == ["so", "that"]:
        body = _clause(words[2:])
    elif lowered[:3] == ["to", "make", "sure"]:
        body = _clause(words[3:])
    elif lowered[:2] == ["to", "ensure"]:
        body = _clause(words[2:])
    elif lowered[:2] == ["making", "sure"]:
        body = _clause(words[2:])
    elif first == "ensuring":
        body = _clause(rest)
    elif first in ("until", "till"):
        body = _clause(rest)
    elif first == "for":
        if rest and rest[-1].lower() in _DURATION_UNITS and len(rest) <= 3:
            body = " ".join(_strip_articles(rest)) + " elapsed"
        else:
            body = _adjective(rest)
    elif first == "to" and rest:
        if rest[0].lower() in verb_lexicon() and rest[0].lower() not in ARTICLES:
            body = _infinitive(rest)
        else:
            body = "reaches " + _clause(rest)
    else:
        body = _clause(words)
    body = body.strip()
    return f"if {body}" if body else None


def guard(node: Node, cond: str, *, name: str | None = None) -> Node:
    """Fallback(Condition ``cond``, ``node``): skip ``node`` when ``cond`` already holds."""
    return fallback(name or node.name, [condition(cond), node])


def is_guarded(node: Node) -> bool:
    """A Fallback whose first child is a Condition (what ``guard`` builds)."""
    return node.type == FALLBACK and bool(node.children) and node.children[0].type == CONDITION


def add_conditions(root: Node) -> Node:
    """Guard every Action with extra specification that is not guarded yet (idempotent)."""

    def visit(node: Node, guarded_parent: bool) -> Node:
        if node.type == "Action":
            cond = None if guarded_parent else condition_text(node.name)
            return guard(node, cond) if cond else node
        if not node.children:
            return node
        guarded = is_guarded(node)
        return node.with_children([visit(c, guarded) for c in node.children])

    return visit(root, False)
