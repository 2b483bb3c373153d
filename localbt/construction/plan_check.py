"""Trees that make physical sense: follow a tree's success path and check, or repair, it against
the skills' declared semantics (``localbt.construction.semantics``).

The tree is followed as BehaviorTree.CPP runs it when it succeeds: a Sequence's children in
order; a Fallback either stops at a Condition that already holds, or runs its first Action (or
subtree), after which its Conditions hold (the Action made them true); decorators and other
controls run their children in order; SubTrees are already inlined by the readers. A leaf
whose skill ``requires`` a fact that does not hold is a violation: the node, its path, the fact.

Repair fixes each violation where it is found and goes on from the repaired state: it inserts
what achieves the missing fact (a Pick of the object, and first the put-back of what a full
gripper holds), and removes a step that would change nothing (a Drop of what is not held, a Pick
of what is already held). A tree without violations comes back as the very same object, so its
bytes cannot change.

The put-back returns the object to where it was picked up, a place only the robot knows: the
skill that gave ``holding(object)`` (Pick) has an ``out`` port (the default palette's
``pick_location``), repair remaps it on the Pick that took the object to a blackboard key of
that object (``pick_location="{screws_pick_location}"``), and the inserted Place reads the same
key as its target (``target="{screws_pick_location}"``): BehaviorTree.CPP's own data flow
between ports, resolved by the robot at run time. The Pick's new port is recorded as a change.
A palette whose holding skill has no ``out`` port puts back at the Place's default target.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from localbt.construction.palette import ACTION_KIND, Palette, Skill
from localbt.construction.semantics import Fact, World, key
from localbt.tree import (
    ACTION,
    BUILTIN_CONTROLS,
    CONDITION,
    LEAF_TYPES,
    SEQUENCE,
    Category,
    Node,
    child_segment,
    portable_control,
)

#: Controls whose success path is one child (a Fallback's first that succeeds).
FALLBACKS = frozenset({"Fallback", "ReactiveFallback", "AsyncFallback", "ManualSelector"})
#: How deep the insertion of one missing fact may chain (Place of the held object, then Pick).
MAX_CHAIN = 4


@dataclass(frozen=True)
class Violation:
    """One step that cannot run where it stands: ``missing`` is the fact it needs."""

    path: str
    node: str  # Place(shipping boxes, online orders)
    name: str  # the step's sentence
    missing: str  # holding(shipping boxes)

    def line(self) -> str:
        return f"{self.path}: {self.node} needs {self.missing} ({self.name!r})"

    def to_json(self) -> dict[str, str]:
        return {"path": self.path, "node": self.node, "name": self.name, "missing": self.missing}


@dataclass(frozen=True)
class Change:
    """One node repair inserted (before the node at ``path``), removed or changed (the node at
    ``path``: a Pick given the output port a put-back reads), and why."""

    change: str  # "inserted", "removed" or "changed"
    node: str
    path: str
    why: str

    def line(self) -> str:
        where = "before" if self.change == "inserted" else "at"
        return f"{self.change} {self.node} {where} {self.path}: {self.why}"

    def to_json(self) -> dict[str, str]:
        return {"change": self.change, "node": self.node, "path": self.path, "why": self.why}


@dataclass(frozen=True)
class PlanResult:
    """The tree after the check (repaired, or as it was), what was found and what changed."""

    root: Node
    violations: tuple[Violation, ...]
    changes: tuple[Change, ...] = ()
    remaining: tuple[Violation, ...] = ()
    repaired: bool = False

    def figures(self, palette: Palette) -> dict[str, Any]:
        """What tree.json records: the palette, violations before and after repair, the changes."""
        out: dict[str, Any] = {"palette": palette.name, "violations": len(self.violations)}
        if self.repaired:
            out["after_repair"] = len(self.remaining)
        else:
            out["repair"] = False
        out["found"] = [v.to_json() for v in self.violations]
        out["changes"] = [c.to_json() for c in self.changes]
        return out


def semantic_skill(node: Node, palette: Palette) -> Skill | None:
    """The palette skill of a leaf, when it declares any semantics (else the leaf is neutral)."""
    if not node.is_leaf:
        return None
    skill = palette.skill(node.skill or node.id or "")
    if skill is None or not (skill.requires or skill.effects):
        return None
    return skill


def port_values(node: Node, skill: Skill) -> dict[str, str]:
    """A leaf's port values, a port it leaves out taking the skill's default."""
    given = dict(node.ports)
    return {p.name: given.get(p.name) or p.default for p in skill.ports}


def shown_node(node: Node, skill: Skill | None = None) -> str:
    """``Place(shipping boxes, online orders)``: the skill and the values of its input ports
    (an output port is what the skill writes, not what it acts on)."""
    ident = node.skill or node.id or node.name
    if skill is None:
        values = dict(node.ports)
    else:
        outs = {p.name for p in skill.ports if p.direction == "out"}
        values = {k: v for k, v in port_values(node, skill).items() if k not in outs}
    return f"{ident}({', '.join(v for v in values.values() if v)})"


def blackboard_key(obj: str, port: str) -> str:
    """The blackboard reference of ``port`` for one object: ``{cpu_fan_pick_location}``
    (lowercase letters, digits and ``_``: a key BehaviorTree.CPP and Groot2 accept)."""
    stem = re.sub(r"[^a-z0-9]+", "_", key(obj)).strip("_") or "object"
    return "{" + f"{stem}_{port}" + "}"


def _out_port(skill: Skill) -> str | None:
    """The output port of a skill that gives ``holding(object)``: where it was picked from."""
    if not any(f.name == "holding" and not f.negated for f in skill.effects):
        return None
    return next((p.name for p in skill.ports if p.direction == "out"), None)


def is_fallback(node: Node) -> bool:
    """A Fallback of any spelling, a custom control included by its portable stand-in."""
    if node.type in FALLBACKS:
        return True
    return (
        node.type not in BUILTIN_CONTROLS
        and node.kind is Category.CONTROL
        and (portable_control(node.type) in FALLBACKS)
    )


@dataclass
class _Run:
    """One pass over a tree: the world, the violations met, and (repairing) the changes."""

    palette: Palette
    repair: bool
    world: World = field(init=False)
    violations: list[Violation] = field(default_factory=list)
    changes: list[Change] = field(default_factory=list)
    #: Violations nothing in the palette could fix (what is left after repair).
    unfixed: list[Violation] = field(default_factory=list)
    skills: dict[str, Skill] = field(init=False)
    #: By object key: the node that last put it in the gripper, its path (None: inserted by
    #: repair), its output port.
    pickers: dict[str, tuple[Node, str | None, str]] = field(default_factory=dict)
    #: Pick nodes a put-back reads from, by identity: (node, its output port, the key).
    remaps: dict[int, tuple[Node, str, str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.world = World(self.palette.capacity)
        self.skills = {s.id: s for s in self.palette.skills if s.requires or s.effects}

    def semantic(self, node: Node) -> Skill | None:
        return self.skills.get(node.skill or node.id or "") if node.type in LEAF_TYPES else None

    # -- composites ------------------------------------------------------------------------

    def visit(self, node: Node, path: str) -> list[Node]:
        """The nodes that replace ``node``: itself, more (insertions) or none (removed)."""
        if node.type in LEAF_TYPES:  # a leaf is always an Action or a Condition (tree.py)
            return self.leaf(node, path)
        if node.kind is Category.CONTROL and is_fallback(node):
            return self.fallback(node, path)
        new: list[Node] = []
        for i, child in enumerate(node.children, 1):
            new.extend(self.visit(child, f"{path}/{child_segment(child, i)}"))
        return _rebuilt(node, new)

    def fallback(self, node: Node, path: str) -> list[Node]:
        guards: list[tuple[Fact, dict[str, str]]] = []
        last = len(node.children)
        for i, child in enumerate(node.children, 1):
            here = f"{path}/{child_segment(child, i)}"
            if child.type == CONDITION and i == last:
                # A Fallback of Conditions only: the last must hold, as in a Sequence.
                kids = list(node.children)
                kids[i - 1 : i] = _one(child, self.leaf(child, here))
                return _rebuilt(node, kids)
            if child.type == CONDITION:
                skill = self.semantic(child)
                if skill is None:
                    continue  # neutral: assume it fails, the next child runs (the dry run's way)
                values = port_values(child, skill)
                if all(self.world.holds(f, values) for f in skill.requires):
                    return [node]  # already true: nothing below runs
                guards.extend((f, values) for f in skill.requires)
                continue
            replaced = self.visit(child, here)
            if not replaced:
                return []  # the guarded step changed nothing: its guard goes with it
            for fact, values in guards:  # the Action made its Conditions true
                self.world.apply(fact, values)
            kids = list(node.children)
            kids[i - 1 : i] = _one(child, replaced)
            return _rebuilt(node, kids)
        return [node]  # pragma: no cover - the last child is a Condition or returned above

    # -- leaves ----------------------------------------------------------------------------

    def leaf(self, node: Node, path: str) -> list[Node]:
        skill = self.semantic(node)
        if skill is None:
            return [node]
        values = port_values(node, skill)
        missing = [f for f in skill.requires if not self.world.holds(f, values)]
        if not missing:
            self._apply(skill, values, node, path)
            return [node]
        shown = shown_node(node, skill)
        found = [Violation(path, shown, node.name, self.world.describe(f, values)) for f in missing]
        self.violations.extend(found)
        why = f"{shown} needs {self.world.describe(missing[0], values)}"
        if (
            skill.kind == ACTION_KIND
            and skill.effects
            and all(self.world.holds(f, values) for f in skill.effects)
        ):
            self._record("removed", shown, path, f"{why}, and would change nothing")
            return []
        inserted: list[Node] = []
        for k, fact in enumerate(missing):
            chain = self.achieve(fact, values, MAX_CHAIN)
            if chain is None:  # nothing in the palette makes it true: reported, left as it is
                self.unfixed.extend(found[k:])
                break
            inserted.extend(chain)
        for extra in inserted:
            self._record("inserted", shown_node(extra, self.semantic(extra)), path, why)
        self._apply(skill, values, node, path)
        return [*inserted, node] if self.repair else [node]

    def _apply(
        self,
        skill: Skill,
        values: Mapping[str, str],
        node: Node | None = None,
        path: str | None = None,
    ) -> None:
        """Apply the effects; a node that takes an object in hand is remembered as its picker
        (``path`` None: a node repair inserted, whose port needs no change of its own)."""
        for fact in skill.effects:
            self.world.apply(fact, values)
        port = _out_port(skill)
        if node is not None and port is not None:
            for fact in skill.effects:
                if fact.name == "holding" and not fact.negated and values.get(fact.args[0]):
                    self.pickers[key(values[fact.args[0]])] = (node, path, port)

    def put_back(self, held: str, budget: int) -> list[Node] | None:
        """Free the gripper of ``held``: a Place at the location its Pick wrote (the Pick gets
        the output port), else the palette's first way that releases it."""
        picked = self.pickers.get(key(held))
        roles = {"object": held}
        if picked is not None:  # the entry the Pick already writes, else one for the object
            given = dict(picked[0].ports).get(picked[2], "")
            entry = given.startswith("{") and given.endswith("}")
            roles["target"] = given if entry else blackboard_key(held, picked[2])
        chain = self._use(_releasers(self.palette), roles, budget)
        if chain and picked is not None and roles["target"] in dict(chain[-1].ports).values():
            thing = re.sub(r"^(the|a|an) ", "", held, flags=re.I)
            chain[-1] = replace(chain[-1], name=f"Put the {thing} back at the pick location")
            node, path, port = picked
            if id(node) not in self.remaps and port not in dict(node.ports):
                self.remaps[id(node)] = (node, port, roles["target"])
                if path is not None:
                    self._record(
                        "changed",
                        shown_node(node, self.semantic(node)),
                        path,
                        f"writes {port}={roles['target']}, read by the put-back of {held}",
                    )
        return chain

    def _record(self, change: str, node: str, path: str, why: str) -> None:
        if self.repair:
            self.changes.append(Change(change, node, path, why))

    # -- making a fact true ------------------------------------------------------------------

    def achieve(self, fact: Fact, values: Mapping[str, str], budget: int) -> list[Node] | None:
        """Nodes that make ``fact`` (of a node with ``values``) true from the current world,
        applied to it as they are made; None when the palette has no way."""
        if self.world.holds(fact, values):
            return []
        if budget <= 0:
            return None
        args = self.world.bound(fact, values) or ()
        if fact.name == "free":
            # Release the oldest held object until there is room (a Fallback's guard made true
            # by its Action may have filled the gripper beyond its capacity).
            out: list[Node] = []
            for _ in range(len(self.world.held)):
                if self.world.holds(fact, values):
                    break
                oldest = self.world.held[0]
                held = self.world.shown.get(oldest, oldest)
                chain = self.put_back(held, budget)
                if chain is None:
                    return None
                out.extend(chain)
            return out if self.world.holds(fact, values) else None
        if fact.name == "holding" and fact.negated:
            return self.put_back(args[0], budget)
        if fact.name == "holding":
            return self._use(_makers(self.palette, "holding"), {"object": args[0]}, budget)
        if fact.name == "at" and not fact.negated:
            return self._use(
                _makers(self.palette, "at"), {"object": args[0], "target": args[1]}, budget
            )
        return None

    def _use(
        self, ways: list[tuple[Skill, Fact]], roles: dict[str, str], budget: int
    ) -> list[Node] | None:
        """The first of ``ways`` (a skill and the effect that does the work) whose ports the
        roles and the skill's defaults fill, with what its own requirements need first."""
        for skill, effect in ways:
            values = _bind(skill, effect, roles)
            if values is None:
                continue
            before: list[Node] = []
            for need in skill.requires:
                chain = self.achieve(need, values, budget - 1)
                if chain is None:
                    break
                before.extend(chain)
            else:
                made = _new_leaf(skill, values)
                self._apply(skill, values, made)
                return [*before, made]
        return None


def _releasers(palette: Palette) -> list[tuple[Skill, Fact]]:
    """Actions that free the gripper of an object: those that also put it somewhere (Place)
    first, then the rest (Drop)."""
    ways = [(s, f) for s in palette.actions for f in s.effects if f.name == "holding" and f.negated]
    return sorted(ways, key=lambda w: not any(e.name == "at" for e in w[0].effects))


def _makers(palette: Palette, name: str) -> list[tuple[Skill, Fact]]:
    """Actions with an effect ``name`` (holding: Pick; at: Place, then Move); those that need
    the object in the gripper first, as a Place does."""
    ways = [(s, f) for s in palette.actions for f in s.effects if f.name == name and not f.negated]
    return sorted(ways, key=lambda w: not any(r.name == "holding" for r in w[0].requires))


def _bind(skill: Skill, effect: Fact, roles: Mapping[str, str]) -> dict[str, str] | None:
    """The skill's port values: the effect's ports take the roles (its first the object, its
    second the target; a Place that releases takes the target of its ``at`` effect), every
    other input port its default; None when one stays empty."""
    role_of = dict(zip(effect.args, ("object", "target")))
    for other in skill.effects:
        if other.name == "at" and not other.negated:
            for port, role in zip(other.args, ("object", "target")):
                role_of.setdefault(port, role)
    values = {}
    for port in skill.ports:
        if port.direction == "out":
            continue
        value = roles.get(role_of.get(port.name, ""), "") or port.default
        if not value:
            return None
        values[port.name] = value
    return values


def _new_leaf(skill: Skill, values: Mapping[str, str]) -> Node:
    try:
        name = skill.phrase.format(**values) if skill.phrase else ""
    except (KeyError, IndexError, ValueError):
        name = ""
    # "Place the tape on the its place": a default that is a possessive takes no article.
    name = re.sub(r"\bthe (its|their) ", r"\1 ", name) or " ".join([skill.id, *values.values()])
    return Node(ACTION, name, id=skill.id, skill=skill.id, ports=tuple(values.items()))


def _one(original: Node, replaced: list[Node]) -> list[Node]:
    """What stands where one child of a Fallback or decorator stood: nothing, the node, or a
    Sequence named after it when repair put steps before it."""
    if len(replaced) <= 1:
        return replaced
    return [Node(SEQUENCE, original.name, tuple(replaced))]


def _rebuilt(node: Node, kids: list[Node]) -> list[Node]:
    """``node`` with ``kids``: the very same object when nothing changed, nothing when no
    child is left (an empty control is not a tree)."""
    if len(kids) == len(node.children) and all(a is b for a, b in zip(kids, node.children)):
        return [node]
    if not kids:
        return []
    if node.kind is Category.DECORATOR and len(kids) > 1:
        kids = _one(node.children[0], kids)
    return [node.with_children(kids)]


def check(root: Node, palette: Palette) -> list[Violation]:
    """Every violation of ``root``'s success path, each judged in the world as a repair would
    leave it (so one missing Pick is one violation, not a cascade)."""
    run = _Run(palette, repair=False)
    run.visit(root, "root")
    return run.violations


def repair(root: Node, palette: Palette) -> PlanResult:
    """``root`` repaired, with what was found, what changed and what is left: the violations
    nothing in the palette could fix (each fix is made in the world the run goes on in, so a
    re-check finds exactly these; scripts/plan_figures.py re-checks every KB tree)."""
    run = _Run(palette, repair=True)
    out = run.visit(root, "root")
    if not run.changes:
        return PlanResult(root, tuple(run.violations), (), tuple(run.violations), repaired=True)
    fixed = out[0] if len(out) == 1 else Node(SEQUENCE, root.name, tuple(out)) if out else root
    fixed = _remapped(fixed, run.remaps)
    return PlanResult(fixed, tuple(run.violations), tuple(run.changes), tuple(run.unfixed), True)


def _remapped(node: Node, remaps: Mapping[int, tuple[Node, str, str]]) -> Node:
    """``node`` with each Pick a put-back reads from given its output port (by identity: the
    Pick the run saw, original or inserted)."""
    if not remaps:
        return node
    hit = remaps.get(id(node))
    if hit is not None and hit[0] is node:
        return replace(node, ports=(*node.ports, (hit[1], hit[2])))
    if not node.children:
        return node
    kids = [_remapped(child, remaps) for child in node.children]
    if all(a is b for a, b in zip(kids, node.children)):
        return node
    return node.with_children(kids)


def review(root: Node, palette: Palette, *, fix: bool = True) -> PlanResult:
    """What ``generate`` and ``run`` do: repair (the default), or only check and keep ``root``."""
    if fix:
        return repair(root, palette)
    return PlanResult(root, tuple(check(root, palette)), repaired=False)
