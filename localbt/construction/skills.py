"""Binding steps to the palette's skills: a leaf becomes ``Pick(object="CPU fan")``.

Grounding reads a step into verb, object, complement and extra specification; here those parts
fill the ports of the skill that realizes the verb. The object fills ``object``; the target is
the noun phrase of a locative complement ("on the motherboard") or of a motion goal ("to the
table"). A composite verb with a decomposition in the palette becomes its skills over the step's
own object and target, with no decoder call; a skill whose port the step cannot fill is left out.
The leaf keeps a sentence as its ``name``; its ``id``/``skill`` is the palette node.
"""

from __future__ import annotations

from dataclasses import replace

from localbt.construction.grounding import GroundedStep
from localbt.construction.palette import Palette, Skill
from localbt.text import ARTICLES
from localbt.tree import ACTION, CONDITION, Node, walk

#: Prepositions whose noun phrase is where the object goes (a ``target`` port).
TARGET_PREPS = frozenset(
    {
        "on",
        "onto",
        "in",
        "into",
        "inside",
        "at",
        "to",
        "toward",
        "towards",
        "under",
        "over",
        "beside",
        "near",
        "against",
        "between",
        "behind",
        "above",
        "below",
    }
)


def noun_phrase(text: str) -> str:
    """``"the CPU fan"`` -> ``"CPU fan"``: leading articles dropped."""
    words = text.split()
    while words and words[0].lower() in ARTICLES:
        words = words[1:]
    return " ".join(words)


#: Prepositions whose noun phrase is what the step is done with (the ``tool`` role).
TOOL_PREPS = frozenset({"with", "using"})
#: Words that end an object's "of ..." or a target's noun phrase: "on the board with care".
_PHRASE_ENDS = TARGET_PREPS | TOOL_PREPS | {"for", "until", "by"}
#: Words that end the tool's noun phrase: "with a cloth and water" -> "cloth".
_TOOL_ENDS = _PHRASE_ENDS | {"and"}


def _words_until(words: list[str], ends: frozenset[str]) -> str:
    """The words up to the first of ``ends``: the one phrase a preposition introduces."""
    out = []
    for w in words:
        if w.lower() in ends:
            break
        out.append(w)
    return " ".join(out)


def _of_phrase(g: GroundedStep) -> str:
    """The "of ..." that belongs to the object: "two slices" + "of butter on the board" ->
    "of butter" (up to the next preposition)."""
    words = (g.complement or "").split()
    if not words or words[0].lower() != "of":
        return ""
    rest = _words_until(words[1:], _PHRASE_ENDS)
    return f"of {rest}" if rest else ""


def target_of(g: GroundedStep) -> str:
    """Where the step puts its object: a locative complement, else a motion goal; or ''.

    The locative phrase may follow the object's own "of ..." or the tool ("Place two slices of
    butter on the board", "Wipe the table with a cloth in the kitchen")."""
    for part in (g.complement, g.extra):
        if not part:
            continue
        words = part.split()
        if part is g.complement and words[0].lower() in ("of", *TOOL_PREPS):
            skip = next((i for i, w in enumerate(words) if w.lower() in TARGET_PREPS), len(words))
            words = words[skip:]
        if words and words[0].lower() in TARGET_PREPS:
            # Only the first phrase: "on the motherboard with care" -> "motherboard".
            phrase = noun_phrase(_words_until(words[1:], _PHRASE_ENDS))
            if phrase:
                return phrase
    return _adverb_target(g)


#: Words that end a step as where its object goes: "Move the chairs aside", "Put the tools away".
ADVERB_TARGETS = frozenset(
    {"aside", "away", "back", "outside", "inside", "upstairs", "downstairs", "forward", "backward"}
)


def _adverb_target(g: GroundedStep) -> str:
    words = g.text.lower().split()
    return words[-1] if len(words) > 2 and words[-1] in ADVERB_TARGETS else ""


def until_of(g: GroundedStep) -> str:
    """What a waiting step waits for: "Wait until the toast pops up" -> "the toast pops up",
    "Wait for the kettle to boil" -> "the kettle to boil", "Wait 5 minutes" -> "5 minutes"."""
    words = g.text.split()[len(g.verb.split()) :]
    for i, w in enumerate(words):
        if w.lower() in ("until", "for", "till"):
            return " ".join(words[i + 1 :])
    return " ".join(words)


def tool_of(g: GroundedStep) -> str:
    """What the step is done with: "Secure the RAM with screws" -> "screws"; or ''."""
    for part in (g.complement, g.extra):
        words = (part or "").split()
        for i, w in enumerate(words):
            if w.lower() in TOOL_PREPS:
                phrase = noun_phrase(_words_until(words[i + 1 :], _TOOL_ENDS))
                if phrase:
                    return phrase
    return ""


def step_args(g: GroundedStep) -> dict[str, str]:
    """The values a step offers: ``object``, ``target`` and ``tool`` (empty when missing), and
    for a waiting step what it waits for (``until``)."""
    obj = " ".join(filter(None, (noun_phrase(g.object), _of_phrase(g))))
    target = target_of(g)
    if target and obj.endswith(f" {target}") and target in ADVERB_TARGETS:
        obj = obj[: -len(target) - 1]  # "Move the chairs aside": the chairs go aside
    args = {"object": obj, "target": target, "tool": tool_of(g)}
    if g.head == "wait":
        args["until"] = until_of(g)
    return args


#: Port names that mean the step's object or target in users' palettes (``NavigateTo(goal)``).
PORT_ALIASES: dict[str, str] = {
    "goal": "target",
    "location": "target",
    "destination": "target",
    "place": "target",
    "pose": "target",
    "container": "target",
    "surface": "target",
    "where": "target",
    "item": "object",
    "obj": "object",
    "thing": "object",
    "door": "object",
}


def fill(
    skill: Skill, args: dict[str, str], *, defaults: bool = False
) -> tuple[tuple[str, str], ...] | None:
    """The skill's input ports filled from ``args`` (and, with ``defaults``, a port the step
    has no value for from the port's declared default); None when an input port stays empty."""
    ports = []
    for p in skill.ports:
        if p.direction == "out":
            continue
        value = args.get(p.name) or args.get(PORT_ALIASES.get(p.name, ""), "")
        if not value and defaults:
            value = p.default
        if not value:
            return None
        ports.append((p.name, value))
    return tuple(ports)


def bound(node: Node, skill: Skill, ports: tuple[tuple[str, str], ...]) -> Node:
    """``node`` as an instance of ``skill`` with ``ports``; its name stays the sentence."""
    return replace(node, id=skill.id, skill=skill.id, ports=ports)


def bind_action(node: Node, g: GroundedStep, palette: Palette, best_verb: str = "") -> Node:
    """The Action bound to the skill of its verb (or of ``best_verb``, the closest capability
    verb); unchanged when no skill realizes it or the step cannot fill the skill's ports."""
    args = step_args(g)
    for verb in (g.verb, best_verb):
        skill = palette.for_verb(verb) if verb else None
        if skill is None:
            continue
        ports = fill(skill, args)
        if ports is None and not args["target"]:
            # "Move to the kitchen": no object, the goal is what is reached.
            ports = fill(skill, {"object": args["object"] or "robot", "target": ""})
        elif ports is None and not args["object"]:
            # "Press down on the seat": what the phrase is on is what the skill acts on.
            ports = fill(skill, {"object": args["target"], "target": ""})
        if ports is None:
            # "Place the cover bolts": a port the step leaves open takes the palette's default.
            ports = fill(skill, args, defaults=True)
        if ports is not None:
            return bound(node, skill, ports)
    return node


def decompose(g: GroundedStep, palette: Palette) -> list[Node] | None:
    """The sub-steps of a composite verb over the step's own object and target, or None."""
    parts = palette.decomposition(g.verb)
    if not parts:
        return None
    args = step_args(g)
    if not args["object"]:
        return None
    kids = []
    for part in parts:
        skill = part.skill
        ports = fill(skill, part.args(args))
        if ports is None:
            continue
        values = dict(ports)
        name = (
            skill.phrase.format(**values)
            if skill.phrase
            else " ".join([skill.id, *values.values()])
        )
        kids.append(Node(ACTION, name, id=skill.id, skill=skill.id, ports=ports))
    return kids or None


def bind_condition(text: str, g: GroundedStep, palette: Palette) -> Node:
    """The Condition ``text`` ("if reaches desired location") as a palette Condition: the one
    whose words appear in the text, else the palette's default; unbound if it has none."""
    node = Node(CONDITION, text)
    words = {w.lower() for w in text.split()}
    args = step_args(g)
    body = text[3:] if text.lower().startswith("if ") else text
    if not args["target"] and g.extra and g.extra.split()[0].lower() == "to":
        args["target"] = noun_phrase(" ".join(g.extra.split()[1:]))
    args["state"] = body
    if not args["object"]:
        args["object"] = args["target"] or "robot"
    return _as_palette_condition(node, words, args, palette) or node


def _as_palette_condition(
    node: Node, words: set[str], args: dict[str, str], palette: Palette
) -> Node | None:
    """``node`` bound to the palette Condition one of ``words`` selects (else the default one)
    whose ports ``args`` fill; None when there is none."""
    conds = palette.conditions
    for skill in [c for c in conds if words & set(c.verbs)] + [c for c in conds if c.default]:
        ports = fill(skill, args)
        if ports is not None:
            return bound(node, skill, ports)
    return None


#: Verbs of a step that only senses: "Check that the eggs are set" is a Condition, not an Action.
SENSING_VERBS = frozenset({"check", "verify", "ensure", "confirm", "make sure"})
#: Words that open the clause a sensing step checks ("Check THAT the lid is sealed").
_CLAUSE_OPENERS = frozenset({"that", "if", "whether"})
#: Verbs that end the subject of a checked clause ("the lid IS sealed" -> lid).
_CLAUSE_VERBS = frozenset(
    "is are was were has have fits fit sits sit stays stay looks look reads read shows show "
    "holds hold can will does do".split()
)


def sensing_condition(g: GroundedStep, palette: Palette) -> Node | None:
    """A sensing step as a palette Condition ("Check that the kettle is cool" ->
    ``Check(object="kettle", state="the kettle is cool")``), or None when the step does not
    sense or the palette has no Condition its values fill."""
    words = g.text.split()
    verb = next(
        (v for v in SENSING_VERBS if [w.lower() for w in words[: len(v.split())]] == v.split()),
        None,
    )
    if verb is None:
        return None
    words = words[len(verb.split()) :]
    opened = bool(words) and words[0].lower() in _CLAUSE_OPENERS
    if opened:
        words = words[1:]
    state = " ".join(words)
    if not state:
        return None
    subject = _words_until(words, _CLAUSE_VERBS)
    if subject != state:
        obj = noun_phrase(subject)
    elif opened:  # "that the fish swim normally": no verb we know; its first noun is the subject
        obj = next((w for w in words if w.lower() not in ARTICLES), "")
    else:  # "Check the oil level": what is checked is the step's object
        obj = step_args(g)["object"]
    args = {**step_args(g), "object": obj or "robot", "state": state}
    return _as_palette_condition(Node(CONDITION, g.text), {w.lower() for w in words}, args, palette)


def unbound_steps(root: Node, palette: Palette) -> list[str]:
    """Leaves no palette skill covers (what ``localbt validate --profile`` lists)."""
    ids = {s.id for s in palette.skills}
    out = []
    for path, node in walk(root):
        if node.is_leaf and (node.id or "") not in ids:
            out.append(f"{path}: {node.name}")
    return out
