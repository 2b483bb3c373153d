"""The robot's skill palette: the BehaviorTree.CPP nodes a robot really has (the paper's L, made
concrete).

A palette declares skills as BT nodes (ID, Action or Condition, ports with direction and
description), the verbs each skill realizes, and how composite verbs decompose into skills.
Generated leaves bind to these skills (``localbt.construction.skills``), so a tree uses a handful
of node types that a robot programmer writes once, instead of one node type per sentence.

Palettes load from YAML/JSON (``localbt/data/palette-default.yaml`` is the default) or from the
``TreeNodesModel`` XML that ``BT::writeTreeNodesModelXML(factory)`` writes; a TreeNodesModel has
no verbs, so each node realizes the verb read from its ID ("OpenDoor" realizes "open").
"""

from __future__ import annotations

import functools
import json
import re
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from localbt import xmlsafe
from localbt.construction.semantics import DEFAULT_CAPACITY, Fact, parse_fact
from localbt.errors import FormatError, LocalBTError, UsageError
from localbt.files import TextFileKind, read_text_file, yaml_error

ACTION_KIND = "Action"
CONDITION_KIND = "Condition"
DIRECTIONS: dict[str, str] = {"in": "input_port", "out": "output_port", "inout": "inout_port"}
_PORT_TAGS = {tag: d for d, tag in DIRECTIONS.items()}
_ID_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CAMEL_RE = re.compile(r"[A-Z][a-z0-9]*|[a-z0-9]+")
_SKILL_KEYS = {
    "id",
    "kind",
    "ports",
    "verbs",
    "phrase",
    "description",
    "default",
    "requires",
    "effects",
}
_PALETTE_KEYS = {
    "name",
    "skills",
    "decompositions",
    "threshold",
    "encoding",
    "capacity",
    "semantics",
}
#: The keys of a semantics overlay for a TreeNodesModel (``treenodesmodel: FILE.xml``).
_OVERLAY_KEYS = {"name", "treenodesmodel", "semantics", "capacity"}


@dataclass(frozen=True)
class Port:
    """One port of a skill: ``name``, ``direction`` (in, out, inout) and what it means.
    ``default``: the value an input port takes when a step has none for it (BehaviorTree.CPP's
    ``default`` attribute; "Place the bolts" is placed at ``target="its place"``)."""

    name: str
    direction: str = "in"
    description: str = ""
    default: str = ""


@dataclass(frozen=True)
class Skill:
    """One node of the palette.

    ``verbs``: the step verbs it realizes ("pick", "pick up", "grab"); for a Condition, the words
    of a condition text that select it ("reaches"). ``phrase``: how a decomposed sub-step reads
    ("Pick up the {object}"). ``default``: the Condition used when no other one matches.
    """

    id: str
    kind: str = ACTION_KIND
    ports: tuple[Port, ...] = ()
    verbs: tuple[str, ...] = ()
    phrase: str = ""
    description: str = ""
    default: bool = False
    #: What must hold before it runs (a Condition: what it reads), and what it makes true
    #: (``localbt.construction.semantics``); both empty: the skill is neutral.
    requires: tuple[Fact, ...] = ()
    effects: tuple[Fact, ...] = ()

    @property
    def port_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.ports)


#: What a decomposition part can fill a port with: the step's object, its target (where the
#: object goes) or its tool (the noun of "with ..." / "using ...").
ROLES: tuple[str, ...] = ("object", "target", "tool")
_PART = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\((.*)\))?\s*$")
_LITERAL = re.compile(r"^'([^']+)'$")


@dataclass(frozen=True)
class Part:
    """One skill of a decomposition and where its ports' values come from.

    ``Move(object=tool, target=object)`` moves the step's tool to its object. A source is a list
    of roles and quoted literals tried in order (``tool|'cloth'``: the step's tool, else a
    cloth); a port not named takes the role of its own name. A part whose input port gets no
    value is left out.
    """

    skill: Skill
    sources: tuple[tuple[str, tuple[str, ...]], ...] = ()

    @property
    def literals(self) -> tuple[str, ...]:
        """The quoted values this part may use ("cloth" of ``tool|'cloth'``)."""
        return tuple(
            m.group(1) for _, alts in self.sources for a in alts if (m := _LITERAL.match(a))
        )

    def args(self, step: dict[str, str]) -> dict[str, str]:
        """The values this part offers its skill's ports, given the step's roles."""
        out = dict(step)
        for port, alternatives in self.sources:
            value = ""
            for alt in alternatives:
                lit = _LITERAL.match(alt)
                value = lit.group(1) if lit else step.get(alt, "")
                if value:
                    break
            out[port] = value
        return out


def parse_part(text: str, skills: dict[str, Skill]) -> Part:
    """``"Pick"`` or ``"Move(object=tool, target=object)"`` as a :class:`Part`; the error says
    what is wrong with ``text`` (the caller names the file and field)."""
    m = _PART.match(text)
    if m is None:
        raise FormatError(f"{text!r} is not 'Skill' or 'Skill(port=role, ...)'")
    ident, inner = m.group(1), m.group(2)
    skill = skills.get(ident)
    if skill is None:
        raise FormatError(f"names {ident!r}, which is not a skill of the palette")
    sources: list[tuple[str, tuple[str, ...]]] = []
    for item in filter(None, (i.strip() for i in (inner or "").split(","))):
        port, eq, value = (x.strip() for x in item.partition("="))
        if not eq or port not in skill.port_names:
            raise FormatError(f"{text!r}: {port!r} is not a port of {ident}")
        alternatives = tuple(a.strip() for a in value.split("|"))
        for alt in alternatives:
            if alt not in ROLES and not _LITERAL.match(alt):
                raise FormatError(
                    f"{text!r}: {alt!r} is not a role ({', '.join(ROLES)}) or a 'quoted' value"
                )
        sources.append((port, alternatives))
    return Part(skill, tuple(sources))


@dataclass(frozen=True)
class Palette:
    """A robot's skills and verb decompositions (verb -> skill IDs, in order)."""

    name: str
    skills: tuple[Skill, ...]
    decompositions: dict[str, tuple[str, ...]] = field(default_factory=dict, hash=False)
    threshold: float | None = None
    encoding: str | None = None
    #: How many objects the gripper holds at once (the ``free`` fact).
    capacity: int = DEFAULT_CAPACITY

    def skill(self, ident: str) -> Skill | None:
        return next((s for s in self.skills if s.id == ident), None)

    @property
    def actions(self) -> tuple[Skill, ...]:
        return tuple(s for s in self.skills if s.kind == ACTION_KIND)

    @property
    def conditions(self) -> tuple[Skill, ...]:
        return tuple(s for s in self.skills if s.kind == CONDITION_KIND)

    @property
    def verbs(self) -> tuple[str, ...]:
        """The capability verbs L: each Action's first verb, once."""
        return tuple(dict.fromkeys(s.verbs[0] for s in self.actions if s.verbs))

    def for_verb(self, verb: str) -> Skill | None:
        """The Action that realizes ``verb`` (the phrase, else its head word)."""
        head = verb.split(" ", 1)[0]
        for wanted in (verb, head):
            for s in self.actions:
                if wanted in s.verbs:
                    return s
        return None

    def decomposition(self, verb: str) -> tuple[Part, ...] | None:
        """The parts ``verb`` decomposes into (the phrase, else its head word), or None."""
        head = verb.split(" ", 1)[0]
        parts = self.decompositions.get(verb) or self.decompositions.get(head)
        if not parts:
            return None
        by_id = {s.id: s for s in self.skills}
        return tuple(parse_part(p, by_id) for p in parts)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "skills": [
                {
                    "id": s.id,
                    "kind": s.kind,
                    "verbs": list(s.verbs),
                    "ports": [
                        {
                            "name": p.name,
                            "direction": p.direction,
                            "description": p.description,
                            **({"default": p.default} if p.default else {}),
                        }
                        for p in s.ports
                    ],
                    **({"phrase": s.phrase} if s.phrase else {}),
                    **({"description": s.description} if s.description else {}),
                    **({"default": True} if s.default else {}),
                    **({"requires": [str(f) for f in s.requires]} if s.requires else {}),
                    **({"effects": [str(f) for f in s.effects]} if s.effects else {}),
                }
                for s in self.skills
            ],
            "decompositions": {k: list(v) for k, v in self.decompositions.items()},
            **({"capacity": self.capacity} if self.capacity != DEFAULT_CAPACITY else {}),
        }


# --- loading --------------------------------------------------------------------------------


def _fail(where: str, field_name: str, why: str) -> FormatError:
    return FormatError(f"{where}: field '{field_name}' {why}")


def _strings(value: Any, where: str, field_name: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [v for v in value.split(",")]
    if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
        raise _fail(where, field_name, "must be a list of non-empty strings")
    return tuple(v.strip().lower() for v in value)


def _port(raw: Any, where: str, field_name: str) -> Port:
    if isinstance(raw, str):
        raw = {"name": raw}
    if not isinstance(raw, dict) or not isinstance(raw.get("name"), str):
        raise _fail(where, field_name, "must be a port name or a mapping with 'name'")
    unknown = sorted(map(str, set(raw) - {"name", "direction", "description", "default"}))
    if unknown:
        raise _fail(where, field_name, f"has unknown key(s) {', '.join(unknown)}")
    direction = raw.get("direction", "in")
    if direction not in DIRECTIONS:
        raise _fail(
            where, f"{field_name}.direction", f"must be one of in, out, inout, not {direction!r}"
        )
    if not _ID_RE.match(raw["name"]) or raw["name"] in ("name", "ID"):
        raise _fail(where, f"{field_name}.name", f"{raw['name']!r} is not a usable port name")
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise _fail(where, f"{field_name}.description", "must be a string")
    default = raw.get("default", "")
    if not isinstance(default, str):
        raise _fail(where, f"{field_name}.default", "must be a string")
    if default and direction == "out":
        raise _fail(where, f"{field_name}.default", "is for input ports only")
    return Port(raw["name"], direction, desc, default.strip())


def _skill(raw: Any, where: str, index: int) -> Skill:
    at = f"skills[{index}]"
    if not isinstance(raw, dict):
        raise _fail(where, at, "must be a mapping with 'id'")
    unknown = sorted(map(str, set(raw) - _SKILL_KEYS))
    if unknown:
        raise _fail(where, at, f"has unknown key(s) {', '.join(unknown)}")
    ident = raw.get("id")
    if not isinstance(ident, str) or not _ID_RE.match(ident):
        raise _fail(where, f"{at}.id", f"must be a node ID (letters, digits, _), not {ident!r}")
    kind = raw.get("kind", ACTION_KIND)
    if kind not in (ACTION_KIND, CONDITION_KIND):
        raise _fail(where, f"{at}.kind", f"must be Action or Condition, not {kind!r}")
    ports_raw = raw.get("ports", [])
    if not isinstance(ports_raw, list):
        raise _fail(where, f"{at}.ports", "must be a list")
    ports = tuple(_port(p, where, f"{at}.ports[{k}]") for k, p in enumerate(ports_raw))
    if len({p.name for p in ports}) != len(ports):
        raise _fail(where, f"{at}.ports", "names a port twice")
    verbs = _strings(raw["verbs"], where, f"{at}.verbs") if "verbs" in raw else verbs_of_id(ident)
    phrase = raw.get("phrase", "")
    if not isinstance(phrase, str):
        raise _fail(where, f"{at}.phrase", "must be a string")
    for hole in re.findall(r"\{(\w+)\}", phrase):
        if hole not in {p.name for p in ports}:
            raise _fail(where, f"{at}.phrase", f"uses {{{hole}}}, which is not a port")
    requires, effects = _semantics(raw, where, at, kind, tuple(p.name for p in ports))
    return Skill(
        ident,
        kind,
        ports,
        verbs,
        phrase,
        str(raw.get("description", "")),
        bool(raw.get("default", False)),
        requires,
        effects,
    )


def _facts(value: Any, where: str, field_name: str, ports: tuple[str, ...]) -> tuple[Fact, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list):
        raise _fail(where, field_name, "must be a list of facts such as 'holding(object)'")
    out = []
    for i, text in enumerate(value):
        try:
            out.append(parse_fact(text, ports))
        except FormatError as exc:
            raise _fail(where, f"{field_name}[{i}]", str(exc)) from None
    return tuple(out)


def _semantics(
    raw: dict[str, Any], where: str, at: str, kind: str, ports: tuple[str, ...]
) -> tuple[tuple[Fact, ...], tuple[Fact, ...]]:
    """A skill's declared ``requires`` and ``effects``; a Condition changes nothing."""
    requires = _facts(raw.get("requires", []), where, f"{at}.requires", ports)
    effects = _facts(raw.get("effects", []), where, f"{at}.effects", ports)
    if effects and kind == CONDITION_KIND:
        raise _fail(where, f"{at}.effects", "is for Actions: a Condition only reads the state")
    return requires, effects


def _capacity(data: dict[str, Any], where: str) -> int:
    value = data.get("capacity", DEFAULT_CAPACITY)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise _fail(where, "capacity", f"must be a whole number of at least 1, not {value!r}")
    return value


def with_semantics(palette: Palette, data: dict[str, Any], where: str) -> Palette:
    """``palette`` with the ``semantics`` of ``data`` (skill ID -> requires/effects) and its
    ``capacity``: how a TreeNodesModel, which has no place for them, is given its skills'
    semantics by a small YAML overlay."""
    raw = data.get("semantics", {}) or {}
    if not isinstance(raw, dict):
        raise _fail(where, "semantics", "must map a skill ID to its requires and effects")
    by_id = {s.id: s for s in palette.skills}
    for ident, decl in raw.items():
        at = f"semantics.{ident}"
        if ident not in by_id:
            raise _fail(where, at, f"names {ident!r}, which is not a skill of the palette")
        if not isinstance(decl, dict) or set(decl) - {"requires", "effects"}:
            raise _fail(where, at, "must be a mapping with requires and/or effects")
        skill = by_id[ident]
        requires, effects = _semantics(decl, where, at, skill.kind, skill.port_names)
        by_id[ident] = replace(skill, requires=requires, effects=effects)
    return replace(
        palette,
        name=str(data.get("name") or palette.name),
        skills=tuple(by_id[s.id] for s in palette.skills),
        capacity=_capacity(data, where) if "capacity" in data else palette.capacity,
    )


def verbs_of_id(ident: str) -> tuple[str, ...]:
    """The verb a node ID names: "OpenDoor" -> ("open",), "NavigateTo" -> ("navigate",)."""
    words = [w.lower() for w in _CAMEL_RE.findall(ident)]
    if words and words[0] == "is" and len(words) > 1:
        return (words[1],)
    return (words[0],) if words else ()


def palette_from_data(data: Any, where: str, default_name: str) -> Palette:
    """A palette from parsed YAML/JSON; errors name ``where`` and the field."""
    if not isinstance(data, dict):
        raise FormatError(f"{where}: a palette must be a mapping with 'skills'")
    unknown = sorted(map(str, set(data) - _PALETTE_KEYS))
    if unknown:
        raise FormatError(f"{where}: unknown field(s) {', '.join(unknown)}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise _fail(where, "name", "must be a non-empty string")
    raw_skills = data.get("skills")
    if not isinstance(raw_skills, list) or not raw_skills:
        raise _fail(where, "skills", "must be a non-empty list")
    skills = tuple(_skill(s, where, i) for i, s in enumerate(raw_skills))
    ids = [s.id for s in skills]
    if len(set(ids)) != len(ids):
        raise _fail(
            where, "skills", f"declares an ID twice: {sorted({i for i in ids if ids.count(i) > 1})}"
        )
    raw_dec = data.get("decompositions", {}) or {}
    if not isinstance(raw_dec, dict):
        raise _fail(where, "decompositions", "must map a verb to a list of skill IDs")
    decompositions: dict[str, tuple[str, ...]] = {}
    for verb, seq in raw_dec.items():
        at = f"decompositions.{verb}"
        if not isinstance(seq, list) or not seq or not all(isinstance(i, str) for i in seq):
            raise _fail(where, at, "must be a non-empty list of skill IDs")
        by_id = {s.id: s for s in skills}
        for part in seq:
            try:
                parse_part(part, by_id)
            except FormatError as exc:
                raise _fail(where, at, str(exc)) from None
        decompositions[str(verb).strip().lower()] = tuple(p.strip() for p in seq)
    threshold = data.get("threshold")
    if threshold is not None and (
        isinstance(threshold, bool) or not isinstance(threshold, (int, float))
    ):
        raise _fail(where, "threshold", "must be a number")
    encoding = data.get("encoding")
    if encoding is not None and not isinstance(encoding, str):
        raise _fail(where, "encoding", "must be a string")
    palette = Palette(
        name.strip(),
        skills,
        decompositions,
        None if threshold is None else float(threshold),
        encoding,
        _capacity(data, where),
    )
    return with_semantics(palette, data, where) if data.get("semantics") else palette


def palette_from_xml(text: str, where: str, default_name: str) -> Palette:
    """A palette from a BehaviorTree.CPP ``TreeNodesModel`` (alone or inside ``<root>``)."""
    try:
        root = xmlsafe.parse(text, source=where)
    except LocalBTError as exc:
        raise FormatError(str(exc)) from None
    model = (
        root
        if root.tag == "TreeNodesModel"
        else next((c for c in root.children if c.tag == "TreeNodesModel"), None)
    )
    if model is None:
        raise FormatError(f"{root.where(where)}: no <TreeNodesModel> element")
    raw: list[dict[str, Any]] = []
    for el in model.children:
        if el.tag not in (ACTION_KIND, CONDITION_KIND):
            continue  # controls, decorators and subtrees are not leaves to bind steps to
        ident = el.get("ID")
        if not ident:
            raise FormatError(f"{el.where(where)}: <{el.tag}> has no ID attribute")
        ports = []
        for p in el.children:
            if p.tag not in _PORT_TAGS:
                raise FormatError(f"{p.where(where)}: <{p.tag}> in {ident} is not a port")
            if not p.get("name"):
                raise FormatError(f"{p.where(where)}: a port of {ident} has no name attribute")
            ports.append(
                {
                    "name": p.get("name"),
                    "direction": _PORT_TAGS[p.tag],
                    "description": p.get("description") or p.text,
                    "default": p.get("default") or "",
                }
            )
        raw.append({"id": ident, "kind": el.tag, "ports": ports})
    if not raw:
        raise FormatError(
            f"{model.where(where)}: the TreeNodesModel declares no Action or Condition"
        )
    return palette_from_data({"name": default_name, "skills": raw}, where, default_name)


#: A palette file: unreadable is a usage error, not UTF-8 a format error naming the byte.
PALETTE_FILE = TextFileKind(
    missing="cannot read palette {path}: No such file or directory",
    directory="cannot read palette {path}: Is a directory",
    unreadable="cannot read palette {path}: {reason}",
    not_utf8="palette {path}:{line}: not UTF-8 (byte 0x{byte:02x})",
    error=UsageError,
)


def load_palette(path: str | Path) -> Palette:
    """Read a palette file: ``.yaml``/``.yml``, ``.json`` or a TreeNodesModel ``.xml``."""
    p = Path(path)
    text = read_text_file(p, PALETTE_FILE)
    suffix = p.suffix.lower()
    if suffix == ".xml":
        return palette_from_xml(text, str(p), p.stem)
    data = parse_mapping(text, p)
    if isinstance(data, dict) and "treenodesmodel" in data:
        return _overlay(data, p)
    return palette_from_data(data, str(p), p.stem)


def _overlay(data: dict[str, Any], p: Path) -> Palette:
    """A semantics overlay: ``treenodesmodel: FILE.xml`` (relative to the overlay) and the
    ``semantics`` its nodes get."""
    unknown = sorted(set(data) - _OVERLAY_KEYS)
    if unknown:
        raise FormatError(
            f"{p}: unknown field(s) {', '.join(unknown)} (an overlay has "
            f"{', '.join(sorted(_OVERLAY_KEYS))})"
        )
    model = data["treenodesmodel"]
    if not isinstance(model, str) or not model.lower().endswith(".xml"):
        raise _fail(str(p), "treenodesmodel", "must name a TreeNodesModel .xml file")
    base = load_palette(p.parent / model)
    return with_semantics(base, data, str(p))


def parse_mapping(text: str, p: Path) -> Any:
    """JSON for ``.json`` files, YAML otherwise; one-line errors with file:line:column."""
    if p.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise FormatError(f"{p}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
        except (ValueError, RecursionError) as exc:
            raise FormatError(f"{p}: invalid JSON: {type(exc).__name__}") from None
    try:
        return yaml.safe_load(text)
    except RecursionError:
        raise FormatError(f"{p}: invalid YAML: nested too deep") from None
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an escape past U+10FFFF
        raise FormatError(yaml_error(exc, p, text)) from None


@functools.lru_cache(maxsize=1)
def default_palette() -> Palette:
    """The paper's primitives as parametrized nodes, with verb decompositions."""
    text = resources.files("localbt").joinpath("data/palette-default.yaml").read_text("utf-8")
    return palette_from_data(yaml.safe_load(text), "palette-default.yaml", "default")
