"""Expanding one non-primitive step into a subtree (paper section 3.2).

Strategy ``recursive``: the prompt keeps the source task, the step becomes the target "<step> in
1 phase", and every resulting step that is still not primitive is expanded the same way, down to
a depth limit. Strategy ``verbs``: the target is "<step> in 1 phase, only use the following verb:
pick, drop, ..." and, beyond the paper, the grammar admits only those verbs as the first word of
a step, so the answer is primitive by construction; depth 1. Strategy ``none`` only grounds.
Beyond the paper too, in both strategies the grammar lets a sub-step speak only of the step's own
object, target and tool ("Wipe the floor" cannot become "Pick up the floor with the right hand;
Place the CPU on the motherboard"), and a step that names none of them stays a leaf.

An expansion that cannot help is refused and the step stays a leaf, and the report says why:
the depth limit is reached, the step is already being expanded higher up (a cycle), the step
names nothing to decompose over, the answer only repeats the step, or the decoder gave nothing
usable. Answers are reused for a step met twice in one tree (the same prompt gives the same
greedy answer).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

from localbt.construction.capabilities import RobotProfile
from localbt.construction.conditions import condition_text, guard
from localbt.construction.grounding import GroundedStep, best_match, ground_step, prime
from localbt.construction.palette import Palette
from localbt.construction.skills import (
    bind_action,
    bind_condition,
    decompose,
    sensing_condition,
    step_args,
)
from localbt.errors import DecodeError, UsageError
from localbt.generation.fragment import decode_phases
from localbt.generation.grammar import MAX_PHRASE_CHARS, GrammarSpec
from localbt.generation.prompts import expansion_target, verb_restricted_target
from localbt.llm.base import Decoder
from localbt.text import imperative_verbs, normalize_step
from localbt.tree import Node, TaskTree, action, sequence

STRATEGIES: tuple[str, ...] = ("recursive", "verbs", "none")

PRIMITIVE = "primitive"  # kept as an Action: its verb is a capability
EXPANDED = "expanded"  # replaced by a Sequence of sub-steps (recursive strategy)
VERBS = "verbs"  # replaced by a Sequence of verb-restricted sub-steps
KEPT = "kept"  # not primitive, but left as an Action; ``note`` says why
DECOMPOSED = "decomposed"  # replaced by the palette's decomposition of its verb (no decoder call)
#: Which way each ``how`` went, for the step report: the palette, the model, or neither.
WAYS: dict[str, str] = {PRIMITIVE: "primitive", DECOMPOSED: "decomposed", EXPANDED: "llm",
                        VERBS: "llm", KEPT: "kept"}


def normalize(step: str) -> str:
    """Comparison key of a step: lowercase words, punctuation and articles dropped, plurals
    kept (``localbt.text.normalize_step`` without its plural folding)."""
    return " ".join(normalize_step(step, fold_plurals=False))


def action_key(step: str) -> str:
    """What a step does: its verb and object, normalized ("Install the desktop in the first
    phase" and "Install desktop" share "install desktop"). Sub-steps with the key of the step
    they expand, or of a step above it, only restate it."""
    try:
        g = ground_step(step)
    except UsageError:
        return normalize(step)
    return normalize(f"{g.verb} {g.object}")


@dataclass(frozen=True)
class StepReport:
    """What construction decided for one step (fragment step or sub-step)."""

    path: str  # position: "root/Phase 2/Step 1", sub-steps add "/Step k"
    step: str
    verb: str
    best_verb: str  # the closest capability verb
    score: float  # its angular similarity
    primitive: bool
    how: str  # PRIMITIVE, EXPANDED, VERBS or KEPT
    depth: int  # 0 for the fragment's steps, +1 per expansion
    condition: str | None = None  # the Condition added above the step, if any
    substeps: int = 0
    note: str | None = None  # why a step was kept, or that an answer was reused
    skill: str | None = None  # the palette skill the leaf is bound to, if any

    @property
    def is_final_leaf(self) -> bool:
        return self.how in (PRIMITIVE, KEPT)

    @property
    def way(self) -> str:
        """"primitive", "decomposed" (palette), "llm" (decoder) or "kept"."""
        return WAYS[self.how]

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "way": self.way}


#: Why a step without an object, target or tool is not given to the model to expand.
NO_PHRASE = "the step names no object, target or tool to decompose it over"


def own_phrases(step: str) -> tuple[str, ...]:
    """The step's object, target and tool as plain noun phrases ("Attach the CPU fan to the
    motherboard" -> ("CPU fan", "motherboard")): all an expansion of the step may speak of."""
    try:
        args = step_args(ground_step(step))
    except UsageError:
        return ()
    out: list[str] = []
    text = f" {step.lower()} "
    for role in ("object", "target", "tool"):
        words = [w for w in args[role].replace(",", " ").split() if w.isascii() and w.isalnum()]
        phrase = " ".join(words)
        if role == "target" and words and words[0].lower() in imperative_verbs() \
                and f" to {phrase.lower()} " in text:
            continue  # "... to test them": a purpose, not a place ("to the test bench" is one)
        if phrase and phrase != "robot" and len(phrase) <= MAX_PHRASE_CHARS and phrase not in out:
            out.append(phrase)
    return tuple(out)


class Grade(NamedTuple):
    """A step, read, with its closest capability verb and score and the primitive verdict."""

    step: str
    grounded: GroundedStep
    best_verb: str
    score: float
    primitive: bool

    def report(
        self, path: str, *, how: str, depth: int, condition: str | None, note: str | None,
        substeps: int = 0, skill: str | None = None,
    ) -> StepReport:
        """The step's report: this grade and what construction did with the step."""
        return StepReport(
            path=path, step=self.step, verb=self.grounded.verb, best_verb=self.best_verb,
            score=round(self.score, 4), primitive=self.primitive, how=how, depth=depth,
            condition=condition, substeps=substeps, note=note, skill=skill,
        )


class Expander:
    """Expands steps with one decoder, source tree and profile; collects ``reports``."""

    def __init__(
        self,
        decoder: Decoder,
        source: TaskTree,
        profile: RobotProfile,
        *,
        strategy: str = "recursive",
        depth_limit: int = 3,
        steps: tuple[int, int] = (2, 6),
        settings: Any = None,
        palette: Palette | None = None,
    ) -> None:
        if strategy not in STRATEGIES:
            raise UsageError(f"expansion strategy {strategy!r} is not one of {', '.join(STRATEGIES)}")
        if depth_limit < 0:
            raise UsageError(f"depth limit {depth_limit} must be 0 or more")
        self.decoder = decoder
        self.source = source
        self.profile = profile
        self.strategy = strategy
        self.depth_limit = depth_limit
        self.steps = steps
        self.settings = settings
        self.palette = palette or profile.skills
        self.reports: list[StepReport] = []
        self._answers: dict[str, list[str] | str] = {}
        self._reused: set[str] = set()

    # -- one step ------------------------------------------------------------------------------

    def expand(
        self,
        step: str,
        path: str,
        *,
        depth: int = 0,
        ancestors: tuple[str, ...] = (),
        guarded: bool = False,
    ) -> Node:
        """The node that replaces the Action ``step``: itself, or a Sequence of sub-steps; with
        a Fallback + Condition above it when the step has extra specification (unless
        ``guarded``: it already has one)."""
        grade = self._grade(step)
        cond = None if guarded else condition_text(grade.grounded)
        slot = len(self.reports)
        node: Node = action(step)
        how, note, children = PRIMITIVE if grade.primitive else KEPT, None, 0
        key = normalize(step)
        # The palette is explicit knowledge and wins over the encoder: a verb a skill realizes
        # binds to it, a verb with a decomposition decomposes even when it sounds primitive.
        direct = self.palette.for_verb(grade.grounded.verb) is not None
        parts = None if direct or self.strategy == "none" else decompose(
            grade.grounded, self.palette)
        sensed = None if parts or direct else sensing_condition(grade.grounded, self.palette)
        if parts:
            node, how, children = self._decomposed(step, parts, path, depth), DECOMPOSED, len(parts)
        elif sensed is not None:
            # "Check that the lid is sealed" senses: the palette's Condition, not an Action.
            node, how, note = sensed, PRIMITIVE, f"a check: the palette's {sensed.skill} condition"
        elif grade.primitive or direct:
            node = bind_action(node, grade.grounded, self.palette, grade.best_verb)
            how = PRIMITIVE
            if not grade.primitive:  # not one of L, but a skill of the palette realizes it
                note = (f"bound to the palette's {node.skill}" if node.skill else
                        "a palette skill realizes the verb, but the step fills none of its ports")
        else:
            if self.strategy == "none":
                note = "expansion off (strategy none)"
            elif key in ancestors or action_key(step) in ancestors:
                note = "cycle: the step is already being expanded above it"
            elif depth >= self.depth_limit:
                note = f"depth limit {self.depth_limit} reached"
            else:
                answer = self._decompose(step)
                if isinstance(answer, str):
                    note = answer
                else:
                    subs, reused = answer, key in self._reused
                    kept_subs, dropped = self._without_self(step, subs)
                    if not kept_subs:
                        note = "expansion returned only the step itself"
                    else:
                        above = ancestors + (key, action_key(step))
                        kids = self._children(kept_subs, path, depth, above)
                        node = sequence(step, kids)
                        children = len(kids)
                        how = VERBS if self.strategy == "verbs" else EXPANDED
                        notes = []
                        if dropped:
                            notes.append(f"dropped {dropped} sub-step(s) repeating the step")
                        if reused:
                            notes.append("answer reused from an identical step")
                        note = "; ".join(notes) or None
        report = grade.report(
            path, how=how, depth=depth, condition=cond, note=note, substeps=children,
            skill=node.skill,
        )
        self.reports.insert(slot, report)
        return self._guard(node, cond, grade.grounded) if cond else node

    def _guard(self, node: Node, cond: str, g: GroundedStep) -> Node:
        """Fallback(palette Condition of ``cond``, ``node``)."""
        guarded = guard(node, cond)
        check = bind_condition(cond, g, self.palette)
        return guarded.with_children([check, *guarded.children[1:]])

    def _decomposed(self, step: str, parts: list[Node], path: str, depth: int) -> Node:
        """The Sequence of the palette's decomposition of ``step``, with one report per part."""
        for i, part in enumerate(parts, 1):
            g = ground_step(part.name)
            self.reports.append(StepReport(
                path=f"{path}/Step {i}", step=part.name, verb=g.verb, best_verb=g.verb,
                score=1.0, primitive=True, how=PRIMITIVE, depth=depth + 1, skill=part.skill,
            ))
        return sequence(step, parts)

    def prime(self, steps: list[str]) -> None:
        """Embed the verbs of ``steps`` in one batch before they are tested one by one."""
        verbs = []
        for s in steps:
            try:
                verbs.append(ground_step(s).verb)
            except UsageError:
                continue
        prime(verbs, self.profile)

    # -- helpers -------------------------------------------------------------------------------

    def _grade(self, step: str) -> Grade:
        """``step`` graded against this expander's robot profile."""
        g = ground_step(step)
        best, score = best_match(g.verb, self.profile)
        return Grade(step, g, best, score, score >= self.profile.threshold)

    def _decompose(self, step: str) -> list[str] | str:
        """Sub-steps from the decoder, or a note saying why there are none (cached per step).

        The grammar lets the sub-steps speak only of the step's own object, target and tool
        (``own_phrases``): a tiny model otherwise lists the other parts of the task or the
        source's, and a step that names none of them is not expanded."""
        key = normalize(step)
        if key in self._answers:
            self._reused.add(key)
            return self._answers[key]
        phrases = own_phrases(step)
        if not phrases:
            self._answers[key] = NO_PHRASE
            return NO_PHRASE
        if self.strategy == "verbs":
            target = verb_restricted_target(step, self.profile.verbs)
            spec = GrammarSpec(phases=(1, 1), steps=self.steps, verbs=self.profile.verbs,
                               phrases=phrases, paired_verbs=self._paired_verbs())
            purpose = "expand-verbs"
        else:
            target = expansion_target(step)
            spec = GrammarSpec(phases=(1, 1), steps=self.steps, phrases=phrases)
            purpose = "expand"
        result: list[str] | str
        try:
            phases = decode_phases(
                self.decoder, self.source, target, spec, purpose=purpose, settings=self.settings
            )
            # A greedy tiny model pads the answer with repeats of its own steps: keep each once.
            result = list(dict.fromkeys(s.strip() for p in phases for s in p if s and s.strip()))
            if not result:
                result = "unusable expansion: no steps in the answer"
        except DecodeError as exc:
            result = f"unusable expansion: {exc}"
        self._answers[key] = result
        return result

    def _paired_verbs(self) -> tuple[str, ...]:
        """The capability verbs whose palette skill needs two values without a default (Move:
        object and target): a sub-step with one of them must name two of the step's phrases,
        or the leaf could not be bound."""
        paired = []
        for verb in self.profile.verbs:
            skill = self.palette.for_verb(verb)
            needed = [] if skill is None else [
                p for p in skill.ports if p.direction != "out" and not p.default]
            if len(needed) >= 2:
                paired.append(verb)
        if len(paired) == len(self.profile.verbs):
            return ()  # a profile of two-port verbs only: the grammar must still admit a step
        return tuple(paired)

    @staticmethod
    def _without_self(step: str, subs: list[str]) -> tuple[list[str], int]:
        """Sub-steps that do not restate the step (same text, or same verb and object)."""
        key, act = normalize(step), action_key(step)
        kept = [s for s in subs if normalize(s) != key and action_key(s) != act]
        return kept, len(subs) - len(kept)

    def _children(
        self, subs: list[str], path: str, depth: int, ancestors: tuple[str, ...]
    ) -> list[Node]:
        kids: list[Node] = []
        self.prime(subs)
        for i, sub in enumerate(subs, 1):
            sub_path = f"{path}/Step {i}"
            if self.strategy == "verbs":
                kids.append(self._verb_leaf(sub, sub_path, depth + 1))
            else:
                kids.append(self.expand(sub, sub_path, depth=depth + 1, ancestors=ancestors))
        return kids

    def _verb_leaf(self, sub: str, path: str, depth: int) -> Node:
        """A verb-restricted sub-step: a leaf, primitive when its verb is a capability verb."""
        grade = self._grade(sub)
        cond = condition_text(grade.grounded)
        how, note = PRIMITIVE, None
        if not grade.primitive:
            how, note = KEPT, "verb-restricted answer is not primitive"
        node = action(sub)
        if grade.primitive:
            node = bind_action(node, grade.grounded, self.palette, grade.best_verb)
        self.reports.append(grade.report(path, how=how, depth=depth, condition=cond, note=note,
                                         skill=node.skill))
        return self._guard(node, cond, grade.grounded) if cond else node
