"""What a skill needs and what it changes, over a small symbolic world (issue 25).

A palette skill may declare ``requires`` and ``effects``: facts over what the gripper holds
(``holding(object)``, ``free`` while it holds fewer objects than the palette's ``capacity``)
and where an object is (``at(object, target)``). The arguments name the skill's ports, so
``Place`` declares ``requires: [holding(object)]`` and ``effects: [at(object, target),
not holding(object)]``. A Condition's ``requires`` is what it reads: it succeeds exactly when
those facts hold. A skill that declares nothing, and a leaf no skill covers, is neutral.

The checker (``localbt.construction.plan_check``) and the stateful stub world
(``localbt.formats.world``) share :class:`World`, so what one calls a violation is where the
other fails.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from localbt.errors import FormatError

#: Fact names and how many port names each takes.
ARITY: dict[str, int] = {"holding": 1, "at": 2, "free": 0}
#: How many objects the gripper holds at once, unless the palette says otherwise.
DEFAULT_CAPACITY = 1
_FACT = re.compile(r"^\s*(not\s+)?([a-z]+)\s*(?:\((.*)\))?\s*$")


@dataclass(frozen=True)
class Fact:
    """``holding(object)``, ``not holding(object)``, ``at(object, target)`` or ``free``; ``args``
    are port names of the skill that declares the fact."""

    name: str
    args: tuple[str, ...] = ()
    negated: bool = False

    def __str__(self) -> str:
        inner = f"({', '.join(self.args)})" if self.args else ""
        return f"{'not ' if self.negated else ''}{self.name}{inner}"


def parse_fact(text: str, ports: tuple[str, ...]) -> Fact:
    """One declared fact; the error says what is wrong with ``text`` (the caller names the
    file and field)."""
    m = _FACT.match(text) if isinstance(text, str) else None
    if m is None:
        hint = " (quote a fact with a comma in a YAML list)" if "(" in str(text) else ""
        raise FormatError(f"{text!r} is not a fact such as 'holding(object)' or 'free'{hint}")
    negated, name, inner = bool(m.group(1)), m.group(2), m.group(3)
    if name not in ARITY:
        raise FormatError(f"{text!r}: {name!r} is not one of {', '.join(ARITY)}")
    args = tuple(a.strip() for a in inner.split(",")) if inner and inner.strip() else ()
    if len(args) != ARITY[name]:
        raise FormatError(f"{text!r}: {name} takes {ARITY[name]} port name(s), not {len(args)}")
    for arg in args:
        if arg not in ports:
            raise FormatError(f"{text!r}: {arg!r} is not a port of the skill")
    if name == "free" and negated:
        raise FormatError(f"{text!r}: say what the gripper holds instead (holding(...))")
    return Fact(name, args, negated)


@functools.lru_cache(maxsize=4096)
def key(value: str) -> str:
    """How two port values are compared: "the CPU Fan" and "CPU fan" are one object."""
    words = value.lower().split()
    while words and words[0] in ("the", "a", "an"):
        words = words[1:]
    return " ".join(words)


@dataclass
class World:
    """The symbolic state one run of a tree changes: held objects (oldest first, at most
    ``capacity``) and where each object was put. Objects are compared by :func:`key`; the
    first spelling met is the one shown."""

    capacity: int = DEFAULT_CAPACITY
    held: list[str] = field(default_factory=list)
    at: dict[str, str] = field(default_factory=dict)
    shown: dict[str, str] = field(default_factory=dict)

    def _k(self, value: str) -> str:
        k = key(value)
        self.shown.setdefault(k, value)
        return k

    def bound(self, fact: Fact, values: Mapping[str, str]) -> tuple[str, ...] | None:
        """The fact's arguments as values of ``values`` (a node's ports); None when one is
        missing (the fact is then not judged)."""
        out = []
        for arg in fact.args:
            value = values.get(arg, "")
            if not value:
                return None
            out.append(value)
        return tuple(out)

    def holds(self, fact: Fact, values: Mapping[str, str]) -> bool:
        """Whether ``fact`` is true now; a fact whose ports are empty counts as true."""
        args = self.bound(fact, values)
        if args is None:
            return True
        if fact.name == "free":
            truth = len(self.held) < self.capacity
        elif fact.name == "holding":
            truth = self._k(args[0]) in self.held
        else:
            truth = self.at.get(self._k(args[0])) == self._k(args[1])
        return truth != fact.negated

    def apply(self, fact: Fact, values: Mapping[str, str]) -> None:
        """Make ``fact`` true (an effect, or a Fallback's Condition its Action made true)."""
        args = self.bound(fact, values)
        if args is None or fact.name == "free":
            return
        obj = self._k(args[0])
        if fact.name == "holding":
            if fact.negated:
                self.held = [h for h in self.held if h != obj]
            elif obj not in self.held:
                self.held.append(obj)
                self.at.pop(obj, None)  # in the gripper, no longer where it was
        elif fact.negated:
            if self.at.get(obj) == self._k(args[1]):
                del self.at[obj]
        else:
            self.at[obj] = self._k(args[1])

    def describe(self, fact: Fact, values: Mapping[str, str]) -> str:
        """The fact with its values, for a report: ``holding(lid)``, ``a free gripper (it
        holds CPU)``."""
        if fact.name == "free":
            holds = ", ".join(self.shown.get(h, h) for h in self.held)
            return f"a free gripper (it holds {holds})" if holds else "a free gripper"
        args = self.bound(fact, values) or fact.args
        return f"{'not ' if fact.negated else ''}{fact.name}({', '.join(args)})"

    def copy(self) -> World:
        return World(self.capacity, list(self.held), dict(self.at), dict(self.shown))
