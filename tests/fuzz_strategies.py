"""Fuzzing: strategies for every input a user hands localbt, and the checks run on each.

Each input kind is a hypothesis strategy of *texts* (valid-looking documents built from the
format's own vocabulary, then broken by a few random mutations) and a check that feeds one text
to the command that reads it, in-process (``localbt.cli.main``), and asserts what the issue asks
of every input: no traceback (exit 0, or 1/2 with a last stderr line ``localbt: error: ...``),
nothing written outside the output folder, no half-written file, and a bound on each example's
time and memory. ``KINDS`` lists them for the property tests (``tests/test_fuzz_inputs.py``) and
for the long run (``scripts/fuzz_long.py``), so the two never drift apart.

The number of examples per kind is ``LOCALBT_FUZZ_EXAMPLES`` (default: the in-suite profile).
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import gc
import io
import json
import os
import resource
import shutil
import signal
import string
import tempfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st

from localbt.cli import main

#: Examples per kind in the suite; the long profile sets the environment variable to 10000.
EXAMPLES = int(os.environ.get("LOCALBT_FUZZ_EXAMPLES", "200"))
#: One example's bounds: seconds of the process's CPU time, and growth of its peak RSS in MiB.
TIME_LIMIT = float(os.environ.get("LOCALBT_FUZZ_SECONDS", "20"))
#: A wall-clock backstop for an example that hangs without computing (a wait, a lock).
WALL_LIMIT = float(os.environ.get("LOCALBT_FUZZ_WALL_SECONDS", str(10 * TIME_LIMIT)))
MEMORY_LIMIT_MB = 512
#: One tree picture in this many is drawn by the real Graphviz ``dot``; the others by the real
#: DOT writer alone (see ``sampled_graphviz``).
DOT_EVERY = max(1, int(os.environ.get("LOCALBT_FUZZ_DOT_EVERY", "16")))
#: A KB id known to the shipped KB: jobs and generate name it so no encoder is loaded.
SOURCE_ID = "tea-making"


class _Expired(BaseException):
    """Raised inside an example by the timer signal: a ``BaseException``, so that no
    ``except Exception`` of the code under test (the batch runner has one) swallows it."""


class Hang(AssertionError):
    """An example ran longer than ``TIME_LIMIT``."""


class Leak(AssertionError):
    """An example raised the process's peak memory by more than ``MEMORY_LIMIT_MB``."""


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@contextlib.contextmanager
def bounded(seconds: float = TIME_LIMIT, wall: float = WALL_LIMIT) -> Iterator[None]:
    """Raise ``Hang`` in the example after ``seconds`` of CPU time or ``wall`` seconds of wall
    clock; ``Leak`` when its peak RSS grew too much.

    CPU time, not wall clock: under ``nice -n 19`` on a machine whose two cores run someone
    else's jobs, this process got about 1% of a core, and a 40 ms batch took over 20 s of wall
    clock (the suite's batch-answer test failed so, and its shrinking gave up after 5 minutes).
    A loop that never ends burns CPU time, so it is still caught; a wait that never ends is
    caught by ``wall``."""
    fired: list[str] = []

    def expire(signum: int, frame: object) -> None:
        fired.append("CPU" if signum == signal.SIGPROF else "wall-clock")
        raise _Expired

    before = _peak_mb()
    previous = signal.signal(signal.SIGALRM, expire), signal.signal(signal.SIGPROF, expire)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    signal.setitimer(signal.ITIMER_REAL, wall)
    try:
        yield
    except _Expired:
        limit = seconds if fired[-1] == "CPU" else wall
        raise Hang(f"example ran longer than {limit} s of {fired[-1]} time") from None
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous[0])
        signal.signal(signal.SIGPROF, previous[1])
    grown = _peak_mb() - before
    if grown > MEMORY_LIMIT_MB:
        raise Leak(f"example raised peak memory by {grown:.0f} MiB")


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Everything loaded so far (the sentence encoder: torch and transformers, millions of
    objects) kept out of the garbage collector's reach while the examples run. Each full
    collection walks every tracked object: with the encoder loaded that was most of a fuzzed
    batch's time (about 1 s of a 1.04 s example on the loaded machine, 33-65 ms with it frozen);
    the examples' own objects are collected as before."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


@dataclass
class Ran:
    """One in-process run of ``localbt``: exit code and what it printed."""

    argv: list[str]
    code: int
    out: str
    err: str


def cli(argv: list[str]) -> Ran:
    """Run ``localbt ARGV`` in-process and check its exit contract (no traceback, one line)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    ran = Ran(argv, code, out.getvalue(), err.getvalue())
    assert "Traceback" not in ran.err, ran
    assert code in (0, 1, 2), ran
    if code != 0 and not (argv[0] == "run" and "localbt: error:" not in ran.err):
        lines = ran.err.rstrip("\n").split("\n")
        assert lines[-1].startswith("localbt: error: "), ran
    return ran


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` and its content (the example folders are small)."""
    files: dict[str, bytes] = {}
    for path in sorted(root.rglob("*")):
        if path.is_file() and not path.is_symlink():
            files[str(path.relative_to(root))] = path.read_bytes()
    return files


def assert_only_changed(before: dict[str, bytes], after: dict[str, bytes], inside: str) -> None:
    """Nothing outside ``inside`` (a top-level folder of the example) changed, and no temporary
    file of an atomic write was left anywhere."""
    for name in set(before) | set(after):
        if not name.startswith(inside + os.sep):
            assert before.get(name) == after.get(name), f"{name} changed outside {inside}"
        assert not (Path(name).name.startswith(".") and name.endswith(".tmp")), name


def _scratch() -> str | None:
    """Where example folders go: ``LOCALBT_FUZZ_TMP``, else Linux's memory filesystem where
    there is one (each example's fsyncs and removals on a real disk cost more than the example
    itself), else the system's temporary folder."""
    chosen = os.environ.get("LOCALBT_FUZZ_TMP")
    if chosen:
        return chosen
    shm = Path("/dev/shm")
    return str(shm) if shm.is_dir() and os.access(shm, os.W_OK) else None


SCRATCH = _scratch()


@contextlib.contextmanager
def workdir() -> Iterator[Path]:
    """A fresh folder per example (hypothesis reuses no pytest fixture between examples)."""
    path = Path(tempfile.mkdtemp(prefix="localbt-fuzz-", dir=SCRATCH))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


# --- mutations --------------------------------------------------------------------------------

#: Pieces that broke parsers before, or that a parser must refuse without a traceback.
HOSTILE = [
    "\x00",
    "\ufeff",
    "\r",
    "\r\n",
    "\t",
    "\u2028",
    "\\ud800",
    "\\u0000",
    "\\n",
    "\\",
    '"',
    "'",
    "NaN",
    "-Infinity",
    "1e999",
    "9" * 400,
    "-0",
    "null",
    "true",
    "[]",
    "{}",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "#",
    "- ",
    "? ",
    "&a ",
    "*a",
    "!!python/object/apply:os.system",
    "!!binary",
    "---",
    "...",
    "%YAML 1.1\n",
    "<",
    ">",
    "&",
    "&amp;",
    "&#0;",
    "&#x110000;",
    "&lt;",
    "&undefined;",
    '<!DOCTYPE r [<!ENTITY e "xxxxxxxx">]>',
    "<![CDATA[x]]>",
    "<!-- c -->",
    "<?pi x?>",
    '<?xml version="1.0" encoding="latin-1"?>',
    "</root>",
    '<SubTree ID="M"/>',
    '<BehaviorTree ID="M">',
    "</BehaviorTree>",
    "<Sequence>",
    "</Sequence>",
    '<Repeat num_cycles="-1">',
    "</Repeat>",
    'num_cycles="99999999999999999999"',
    ' ID=""',
    ' name=""',
    ' _autoremap="true"',
    ' main_tree_to_execute="M"',
    ' BTCPP_format="3"',
    "{goal}",
    "{",
    "../",
    "/etc/passwd",
    "Phase 1.",
    "Step 1. ",
    ";",
    ".",
    " in 0 phases",
    " in 99999999999999999999 phases",
    ", only use the following verb: ",
    " with ",
    "é",
    "\u202e",
    "😀",
]


# The strategies a draw uses are built once, here and below: hypothesis validates and analyses
# each strategy object the first time it draws from it, which for a strategy built anew inside
# every draw cost more than the draw itself (the roundtrip kind: 56 ms of 65 ms an example).
_OP = st.sampled_from(["cut", "insert", "insert", "dup", "truncate", "char"])
_PIECE = st.sampled_from(HOSTILE) | st.text(max_size=6)
_CHAR = st.characters()
_REPEAT = st.integers(1, 4)


@st.composite
def mutated(draw: st.DrawFn, base: st.SearchStrategy[str], max_mutations: int = 3) -> str:
    """``base`` text, sometimes left valid, else broken by cuts, inserts, duplications."""
    text = draw(base)
    for _ in range(draw(st.integers(0, max_mutations))):
        n = len(text)
        i = draw(st.integers(0, n))
        op = draw(_OP)
        if op == "cut":
            j = draw(st.integers(i, min(n, i + 40)))
            text = text[:i] + text[j:]
        elif op == "insert":
            piece = draw(_PIECE)
            text = text[:i] + piece + text[i:]
        elif op == "dup":
            j = draw(st.integers(i, min(n, i + 80)))
            text = text[:j] + text[i:j] * draw(_REPEAT) + text[j:]
        elif op == "truncate":
            text = text[:i]
        else:
            text = text[:i] + draw(_CHAR) + text[i + 1 :]
    return text


# --- vocabularies -----------------------------------------------------------------------------

WORD = st.sampled_from(
    "pick place the cup on table open door robot gripper box screw fan pour tea water move to "
    "and wait until it is Pick Place".split()
)
WORDS = st.lists(WORD, min_size=1, max_size=6).map(" ".join)
SHORT_TEXT = st.text(max_size=12)
_ID_CHARS = string.ascii_letters + string.digits + "_"
#: Node-ID-like words (some start with a digit: not an ID, as a stranger's file may have).
IDENT = st.sampled_from(["Pick", "Place", "M", "T1", "IsHolding", "x"]) | st.text(
    alphabet=_ID_CHARS, min_size=1, max_size=8
)
SLUG = st.sampled_from(["tea", "wheel-assembly", "a-1"]) | st.text(
    alphabet=string.ascii_lowercase + string.digits + "-", min_size=1, max_size=12
)
NUMBER_TEXT = st.sampled_from(["0", "1", "2", "3", "-1", "10", "1.5", "x", "", "99999999999"])
ATTR_VALUE = WORDS | IDENT | NUMBER_TEXT | SHORT_TEXT | st.sampled_from(["{goal}", "true"])

#: JSON scalars of every type, for fields that expect one of them.
JSON_SCALAR = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=False, allow_infinity=False)
    | WORDS
    | SHORT_TEXT
)
JSON_ANY = st.recursive(
    JSON_SCALAR,
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(SHORT_TEXT, kids, max_size=3),
    max_leaves=6,
)


# --- localbt.tree/1 and /2 JSON ---------------------------------------------------------------

NODE_TYPES = [
    "Action",
    "Condition",
    "Sequence",
    "Fallback",
    "Parallel",
    "Inverter",
    "Repeat",
    "RetryUntilSuccessful",
    "ReactiveSequence",
    "PipelineSequence",
    "MyNode",
    "SubTree",
    "",
]


def _node_json(leaf_only: bool = False) -> st.SearchStrategy[dict[str, Any]]:
    def node(children: st.SearchStrategy[Any] | None) -> st.SearchStrategy[dict[str, Any]]:
        fields: dict[str, st.SearchStrategy[Any]] = {
            "type": st.sampled_from(NODE_TYPES) | JSON_SCALAR,
            "name": WORDS | JSON_SCALAR,
        }
        optional: dict[str, st.SearchStrategy[Any]] = {
            "id": IDENT | JSON_SCALAR,
            "skill": st.sampled_from(["Pick", "Place", "Open", "Nope"]) | JSON_SCALAR,
            "category": st.sampled_from(["control", "decorator", "action", "x"]) | JSON_SCALAR,
            "ports": st.dictionaries(IDENT, ATTR_VALUE | JSON_SCALAR, max_size=2) | JSON_ANY,
            "args": st.dictionaries(st.sampled_from(["object", "target", "x"]), WORDS, max_size=2)
            | JSON_ANY,
            "x_note": JSON_ANY,
        }
        own = st.fixed_dictionaries(fields, optional=optional)
        if children is None:
            return own
        kids = st.lists(children, max_size=4) | JSON_SCALAR
        return st.tuples(own, kids).map(lambda pair: {**pair[0], "children": pair[1]})

    leaf = node(None)
    if leaf_only:
        return leaf
    return st.recursive(leaf, node, max_leaves=10)


#: Node objects of every shape, valid and not (built once: building one per draw is slow).
NODE_JSON = _node_json()


_DOC_FIELDS = st.fixed_dictionaries(
    {
        "format": st.sampled_from(["localbt.tree/1", "localbt.tree/2"])
        | st.sampled_from(["localbt.tree/3", "", None, 1]),
        "task": WORDS | JSON_SCALAR,
    },
    optional={
        "id": SLUG | JSON_SCALAR,
        "domain": SLUG | JSON_SCALAR,
        "description": WORDS | JSON_SCALAR,
        "source": st.none()
        | st.fixed_dictionaries(
            {"id": SLUG, "task": WORDS},
            optional={"score": st.floats(-1, 1) | JSON_SCALAR, "x": JSON_SCALAR},
        )
        | JSON_SCALAR,
        "x_extra": JSON_ANY,
    },
)
_ONE_IN_TEN = st.integers(0, 9)


@st.composite
def _tree_doc(draw: st.DrawFn) -> dict[str, Any]:
    doc = draw(_DOC_FIELDS)
    if draw(_ONE_IN_TEN):
        doc["root"] = draw(NODE_JSON)
    return doc


REPO = Path(__file__).resolve().parents[1]


@functools.lru_cache(maxsize=1)
def _seed_json() -> tuple[str, ...]:
    """Real tree files to mutate: every 8th entry of the shipped KB (sorted, so fixed)."""
    return tuple(p.read_text(encoding="utf-8") for p in sorted((REPO / "kb").glob("*.json"))[::8])


@functools.lru_cache(maxsize=1)
def _seed_xml() -> tuple[str, ...]:
    """Real BehaviorTree.CPP files to mutate: the BTGenBot data set's trees (Nav2 and others)."""
    data = json.loads((REPO / "tests" / "data" / "btgenbot" / "bt_dataset.json").read_text("utf-8"))
    return tuple(item["output"] for item in data[::3] if "<root" in item.get("output", ""))


def _valid_tree_json() -> st.SearchStrategy[str]:
    """Random valid trees (``tree_strategies``) and real KB files, as localbt.tree JSON."""
    from tree_strategies import task_trees

    from localbt.formats import treejson

    return task_trees().map(treejson.dumps) | st.sampled_from(_seed_json())


def _dump_json(doc: Any) -> str:
    return json.dumps(doc, indent=2, ensure_ascii=False)


TREE_JSON = mutated(_valid_tree_json() | _tree_doc().map(_dump_json))


# --- BehaviorTree.CPP XML ---------------------------------------------------------------------

XML_TAGS = [
    "Sequence",
    "Fallback",
    "ReactiveSequence",
    "ReactiveFallback",
    "SequenceStar",
    "Parallel",
    "Inverter",
    "ForceSuccess",
    "Repeat",
    "RetryUntilSuccessful",
    "RetryUntilSuccesful",
    "KeepRunningUntilFailure",
    "Timeout",
    "Delay",
    "Switch2",
    "IfThenElse",
    "WhileDoElse",
    "Action",
    "Condition",
    "Control",
    "Decorator",
    "SubTree",
    "SubTreePlus",
    "AlwaysSuccess",
    "SetBlackboard",
    "Script",
    "ScriptCondition",
    "Sleep",
    "Pick",
    "IsHolding",
    "MoveArm",
    "PipelineSequence",
    "RecoveryNode",
    "BlackboardCheckInt",
    "Precondition",
]
XML_ATTRS = [
    "ID",
    "name",
    "num_cycles",
    "num_attempts",
    "success_count",
    "failure_count",
    "success_threshold",
    "failure_threshold",
    "msec",
    "delay_msec",
    "variable",
    "case_1",
    "code",
    "value",
    "output_key",
    "_autoremap",
    "__shared_blackboard",
    "_localbt_type",
    "_p.object",
    "object",
    "target",
    "goal",
    "if",
    "else",
]


def _escape(text: str) -> str:
    return (
        text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")
    )


def _render(tag: str, attrs: dict[str, str], kids: list[str], text: str | None) -> str:
    opening = tag + "".join(f' {k}="{_escape(v)}"' for k, v in attrs.items())
    body = "".join(kids) + (_escape(text) if text else "")
    return f"<{opening}>{body}</{tag}>" if body else f"<{opening}/>"


_TAG = st.sampled_from(XML_TAGS) | IDENT
_ATTRS = st.dictionaries(st.sampled_from(XML_ATTRS) | IDENT, ATTR_VALUE | IDENT, max_size=3)
_TEXT = st.none() | st.none() | st.none() | WORDS
#: One element of a tree, with children, as text.
ELEMENT = st.recursive(
    st.builds(_render, _TAG, _ATTRS, st.just([]), _TEXT),
    lambda kids: st.builds(_render, _TAG, _ATTRS, st.lists(kids, max_size=3), _TEXT),
    max_leaves=12,
)


_VERSION = st.sampled_from(['BTCPP_format="4"', 'BTCPP_format="3"', "", 'BTCPP_format="x"'])
_TREE_IDS = st.lists(
    st.sampled_from(["M", "T1", "T2"]) | IDENT, min_size=1, max_size=3, unique=True
)
#: main_tree_to_execute: the first tree's ID ("first"), none, or an ID no tree has.
_MAIN = st.sampled_from(["first", "", ' main_tree_to_execute="Z"'])
_DECL = st.sampled_from(['<?xml version="1.0" encoding="UTF-8"?>\n', "", "<!-- c -->"])


@st.composite
def _btcpp_doc(draw: st.DrawFn) -> str:
    version = draw(_VERSION)
    ids = draw(_TREE_IDS)
    main = draw(_MAIN)
    if main == "first":
        main = f' main_tree_to_execute="{ids[0]}"'
    trees = "".join(f'<BehaviorTree ID="{i}">{draw(ELEMENT)}</BehaviorTree>' for i in ids)
    model = ""
    if draw(st.booleans()):
        model = draw(TREE_NODES_MODEL)
    decl = draw(_DECL)
    return f"{decl}<root {version}{main}>{trees}{model}</root>\n"


_MODEL_COUNT = st.integers(0, 4)
_MODEL_KIND = st.sampled_from(["Action", "Condition", "Control", "Decorator", "SubTree", "X"])
_MODEL_ID = st.sampled_from(["Pick", "Place", "IsHolding", "MoveArm", ""]) | IDENT
_PORT_COUNT = st.integers(0, 2)
_PORT_TAG = st.sampled_from(["input_port", "output_port", "inout_port", "port"])
_PORT_NAME = IDENT | SHORT_TEXT


@st.composite
def _tree_nodes_model(draw: st.DrawFn) -> str:
    parts = []
    for _ in range(draw(_MODEL_COUNT)):
        kind = draw(_MODEL_KIND)
        ident = draw(_MODEL_ID)
        ports = []
        for _ in range(draw(_PORT_COUNT)):
            tag = draw(_PORT_TAG)
            name = _escape(draw(_PORT_NAME))
            default = f' default="{_escape(draw(WORDS))}"' if draw(st.booleans()) else ""
            ports.append(f'<{tag} name="{name}"{default}>{_escape(draw(WORDS))}</{tag}>')
        parts.append(f'<{kind} ID="{_escape(ident)}">{"".join(ports)}</{kind}>')
    return f"<TreeNodesModel>{''.join(parts)}</TreeNodesModel>"


TREE_NODES_MODEL = _tree_nodes_model()


def _valid_xml() -> st.SearchStrategy[str]:
    from tree_strategies import task_trees

    from localbt.formats.btcpp_write import to_xml

    return st.sampled_from(_seed_xml()) | st.builds(
        lambda t, portable, mode: to_xml(t, portable=portable, subtrees=mode),
        task_trees(),
        st.booleans(),
        st.sampled_from(["inline", "keep", "phases"]),
    )


TREE_XML = mutated(_valid_xml() | _btcpp_doc())


# --- palettes ---------------------------------------------------------------------------------


_PORT = st.sampled_from(["object", "target", "until", "name", "ID", "9x"]) | st.fixed_dictionaries(
    {"name": st.sampled_from(["object", "target"]) | JSON_SCALAR},
    optional={
        "direction": st.sampled_from(["in", "out", "inout", "sideways"]) | JSON_SCALAR,
        "description": WORDS | JSON_SCALAR,
        "default": WORDS | JSON_SCALAR,
        "x": JSON_SCALAR,
    },
)
_SKILL = st.fixed_dictionaries(
    {"id": st.sampled_from(["Pick", "Place", "OpenDoor", "IsHolding", "9bad"]) | JSON_SCALAR},
    optional={
        "kind": st.sampled_from(["Action", "Condition", "Control"]) | JSON_SCALAR,
        "ports": st.lists(_PORT, max_size=3) | JSON_SCALAR,
        "verbs": st.lists(WORD | JSON_SCALAR, max_size=3) | WORDS | JSON_SCALAR,
        "phrase": st.sampled_from(["Pick up the {object}", "Go to {target}", "{nope}"])
        | JSON_SCALAR,
        "description": WORDS | JSON_SCALAR,
        "default": JSON_SCALAR,
        "x": JSON_SCALAR,
    },
)
_PALETTE = st.fixed_dictionaries(
    {"skills": st.lists(_SKILL, max_size=4) | JSON_SCALAR},
    optional={
        "name": WORDS | JSON_SCALAR,
        "decompositions": st.dictionaries(
            WORD | JSON_SCALAR,
            st.lists(st.sampled_from(["Pick", "Place(object)", "Nope", "Pick("]), max_size=3)
            | JSON_SCALAR,
            max_size=2,
        )
        | JSON_SCALAR,
        "threshold": st.floats(0, 1) | JSON_SCALAR,
        "encoding": WORDS | JSON_SCALAR,
    },
)


_ONE_IN_FIVE = st.integers(0, 4)
_ODD_KEY = st.integers(0, 9) | st.booleans() | st.none()


@st.composite
def _palette_data(draw: st.DrawFn) -> dict[Any, Any]:
    data: dict[Any, Any] = draw(_PALETTE)
    if draw(_ONE_IN_FIVE) == 0:  # YAML allows keys that are not strings
        data[draw(_ODD_KEY)] = draw(JSON_SCALAR)
    if draw(_ONE_IN_FIVE) == 0:
        data[draw(IDENT)] = draw(JSON_SCALAR)
    return data


def _yaml(data: Any) -> str:
    return yaml.safe_dump(data, allow_unicode=True, sort_keys=False)


PALETTE = st.one_of(
    st.tuples(st.just(".yaml"), mutated(_palette_data().map(_yaml))),
    st.tuples(
        st.just(".json"),
        mutated(_palette_data().map(lambda d: json.dumps({str(k): v for k, v in d.items()}))),
    ),
    st.tuples(
        st.just(".xml"),
        mutated(
            st.builds(
                lambda m, wrap: f'<root BTCPP_format="4">{m}</root>' if wrap else m,
                TREE_NODES_MODEL,
                st.booleans(),
            )
        ),
    ),
)


# --- KB entries (kb add: tree.json; kb import: XML) -----------------------------------------


_ENTRY_PHASES = st.lists(st.lists(WORDS, min_size=1, max_size=3), min_size=1, max_size=3)
_ENTRY_ID = st.none() | SLUG | st.sampled_from(["Bad Id", "../x", ""])
_ENTRY_DOMAIN = st.none() | SLUG | st.sampled_from(["Bad Domain"])
_ENTRY_DESCRIPTION = st.none() | WORDS


@st.composite
def _kb_entry_doc(draw: st.DrawFn) -> str:
    from localbt.formats import treejson
    from localbt.tree import TaskTree, three_layer

    task = draw(WORDS)
    phases = draw(_ENTRY_PHASES)
    tree = TaskTree(
        task,
        three_layer(task, phases),
        id=draw(_ENTRY_ID),
        domain=draw(_ENTRY_DOMAIN),
        description=draw(_ENTRY_DESCRIPTION),
    )
    return treejson.dumps(tree)


KB_ENTRY = mutated(_kb_entry_doc() | TREE_JSON)
KB_XML = TREE_XML


# --- job files --------------------------------------------------------------------------------


#: One job of a .jsonl/.yaml file: every option, valid values and others.
JOB_OBJ = st.fixed_dictionaries(
    {"task": WORDS | JSON_SCALAR},
    optional={
        "id": SLUG | st.sampled_from(["../up", "summary.json", "a/b", ".hidden", ""]) | JSON_SCALAR,
        "phases": st.integers(-1, 12) | JSON_SCALAR,
        "expand": st.sampled_from(["none", "verbs", "recursive", "nope"]) | JSON_SCALAR,
        "verbs": st.sampled_from(["pick,place", "", ",", "pick"])
        | st.lists(WORD, max_size=2)
        | JSON_SCALAR,
        "source": st.sampled_from([SOURCE_ID, "no-such-entry"]) | JSON_SCALAR,
        "model": st.sampled_from(["nope", "x.gguf"]) | JSON_SCALAR,
        "profile": st.sampled_from(["no-such.yaml"]) | JSON_SCALAR,
        "x": JSON_SCALAR,
    },
)


def _job_obj() -> st.SearchStrategy[dict[str, Any]]:
    return JOB_OBJ


JOB_LINES_TXT = st.lists(WORDS | SHORT_TEXT | st.sampled_from(["# comment", "", "  "]), max_size=5)
JOBS = st.one_of(
    st.tuples(st.just(".txt"), mutated(JOB_LINES_TXT.map("\n".join))),
    st.tuples(
        st.just(".jsonl"),
        mutated(st.lists(_job_obj().map(json.dumps), max_size=5).map("\n".join)),
    ),
    st.tuples(
        st.just(".yaml"),
        mutated(
            st.builds(
                lambda jobs, wrapped: _yaml({"jobs": jobs} if wrapped else jobs),
                st.lists(_job_obj() | WORDS, max_size=4),
                st.booleans(),
            )
        ),
    ),
)


# --- Phase-Step answers and task strings -------------------------------------------------------


_UP_TO_FOUR = st.integers(0, 4)
_ONE_IN_SIX = st.integers(0, 5)
#: Phase p's number: p itself (twice as likely), 0 or 99.
_PHASE_NUMBER = st.sampled_from(["p", "p", 0, 99])
_STEP_END = st.sampled_from([";", ".", ";", "", ",", "!"])
_JUNK_LINE = WORDS | SHORT_TEXT
_SEP = st.sampled_from(["\n", "\r\n", "\r"])
_ANSWER_END = st.sampled_from(["\n", "", "Step", "Pha", "Step 9"])


@st.composite
def _answer(draw: st.DrawFn) -> str:
    lines = []
    for p in range(1, draw(_UP_TO_FOUR) + 1):
        if draw(_ONE_IN_SIX):
            number = draw(_PHASE_NUMBER)
            lines.append(f"Phase {p if number == 'p' else number}.")
        for s in range(1, draw(_UP_TO_FOUR) + 1):
            end = draw(_STEP_END)
            lines.append(f"Step {s}. {draw(WORDS)}{end}")
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), draw(_JUNK_LINE))
    sep = draw(_SEP)
    return sep.join(lines) + draw(_ANSWER_END)


ANSWER = mutated(_answer())


_TOOL = WORDS | st.just("")
_PHASE_COUNT = st.sampled_from(["1", "3", "0", "five", "twelve", "-2", "99999999999999999999"])
_VERB_LIST = st.lists(WORD | SHORT_TEXT, max_size=3)


@st.composite
def _task(draw: st.DrawFn) -> str:
    text = draw(_JUNK_LINE)
    if draw(st.booleans()):
        text += " with " + draw(_TOOL)
    if draw(st.booleans()):
        n = draw(_PHASE_COUNT)
        text += f" in {n} phase{'s' if draw(st.booleans()) else ''}"
    if draw(st.booleans()):
        verbs = draw(_VERB_LIST)
        text += ", only use the following verb: " + ", ".join(verbs)
    return text


TASK = mutated(_task())


# --- checks -----------------------------------------------------------------------------------


def check_tree_text(text: str, suffix: str) -> None:
    """validate, export and tick agree: what validate accepts, export (xml, json) and tick
    (py_trees) accept too, and the files written validate again; txt (Phase-Step) only carries
    trees with phases, so it is held to a clean exit. Every command exits cleanly whatever the
    file holds, and writes nothing but its ``-o`` file."""
    with workdir() as d:
        tree = d / f"tree{suffix}"
        tree.write_text(text, encoding="utf-8", errors="surrogatepass")
        out = d / "out"
        out.mkdir()
        before = snapshot(d)
        ok = cli(["validate", str(tree)]).code == 0
        for fmt in ("xml", "json", "txt"):
            target = out / f"t.{fmt}"
            ran = cli(["export", str(tree), "--to", fmt, "-o", str(target)])
            if ok and fmt != "txt":
                assert ran.code == 0, ran
            assert target.exists() == (ran.code == 0), ran
        ticked = cli(["tick", str(tree), "--max-ticks", "3"])
        if ok:
            assert ticked.code == 0, ticked
            for fmt in ("xml", "json"):
                again = cli(["validate", str(out / f"t.{fmt}")])
                assert again.code == 0, again
        assert_only_changed(before, snapshot(d), "out")


def check_tree_json(text: str) -> None:
    check_tree_text(text, ".json")


def check_tree_xml(text: str) -> None:
    check_tree_text(text, ".xml")


_PALETTE_TREE = json.dumps(
    {
        "format": "localbt.tree/1",
        "task": "Pick the cup",
        "root": {
            "type": "Sequence",
            "name": "Pick the cup",
            "children": [{"type": "Action", "name": "Pick up the cup"}],
        },
    }
)


def check_palette(item: tuple[str, str]) -> None:
    """A palette file read by validate, export and tick (btcpp registers its skills)."""
    suffix, text = item
    with workdir() as d:
        palette = d / f"palette{suffix}"
        palette.write_text(text, encoding="utf-8", errors="surrogatepass")
        tree = d / "tree.json"
        tree.write_text(_PALETTE_TREE, encoding="utf-8")
        (d / "out").mkdir()
        before = snapshot(d)
        ok = cli(["validate", str(tree), "--profile", str(palette)]).code == 0
        ran = cli(
            [
                "export",
                str(tree),
                "--to",
                "xml",
                "--profile",
                str(palette),
                "-o",
                str(d / "out" / "t.xml"),
            ]
        )
        assert (ran.code == 0) == ok, ran
        assert_only_changed(before, snapshot(d), "out")


def _kb_dir(d: Path) -> Path:
    """A one-entry KB (``one``): the commands that read a KB read it in a millisecond."""
    kb = d / "kb"
    kb.mkdir()
    (kb / "one.json").write_text(
        json.dumps(
            {
                "format": "localbt.tree/1",
                "id": "one",
                "task": "Make tea",
                "domain": "kitchen",
                "root": {
                    "type": "Sequence",
                    "name": "Make tea",
                    "children": [
                        {
                            "type": "Sequence",
                            "name": "Phase 1",
                            "children": [{"type": "Action", "name": "Boil the water"}],
                        }
                    ],
                },
            }
        ),
        encoding="utf-8",
    )
    return kb


def check_kb_add(text: str) -> None:
    """``kb add``: a clean exit, and the KB it leaves still loads (``kb list``)."""
    with workdir() as d:
        kb = _kb_dir(d)
        entry = d / "entry.json"
        entry.write_text(text, encoding="utf-8", errors="surrogatepass")
        before = snapshot(d)
        ran = cli(["kb", "add", str(entry), "--kb", str(kb)])
        if ran.code != 0:
            ran = cli(["kb", "add", str(entry), "--kb", str(kb), "--id", "two", "--domain", "misc"])
        after = snapshot(d)
        assert_only_changed(before, after, "kb")
        assert (ran.code == 0) == (len(after) == len(before) + 1), ran
        assert cli(["kb", "list", "--kb", str(kb)]).code == 0


def check_kb_import(text: str) -> None:
    """``kb import``: a clean exit, and the KB it leaves still loads (``kb list``)."""
    with workdir() as d:
        kb = _kb_dir(d)
        src = d / "src"
        src.mkdir()
        (src / "fuzzed-tree.xml").write_text(text, encoding="utf-8", errors="surrogatepass")
        before = snapshot(d)
        ran = cli(["kb", "import", str(src), "--kb", str(kb)])
        after = snapshot(d)
        assert_only_changed(before, after, "kb")
        assert (ran.code == 0) == (len(after) == len(before) + 1), ran
        assert cli(["kb", "list", "--kb", str(kb)]).code == 0


@functools.lru_cache(maxsize=1)
def tiny_kb() -> str:
    """The one-entry KB for ``generate`` (made once per process, removed at exit)."""
    folder = Path(tempfile.mkdtemp(prefix="localbt-fuzz-kb-", dir=SCRATCH))
    atexit.register(shutil.rmtree, folder, True)
    return str(_kb_dir(folder))


class _Scripted:
    """A generator for job-file fuzzing: every job gets the same small tree, fast."""

    def __init__(self, model: str | None = None, **_: Any) -> None:
        self.model = model

    def describe(self) -> dict[str, Any]:
        return {"model": {"id": "scripted"}}

    def generate(self, task: str, **options: Any) -> Any:
        from localbt.pipeline import GenerationResult
        from localbt.tree import TaskTree, three_layer

        if options.get("source") not in (None, SOURCE_ID):
            from localbt.errors import KBError

            raise KBError(f"no KB entry {options['source']!r}")
        from localbt.taskspec import parse_task

        task = parse_task(task).text  # as the pipeline reads it: one line, printable
        tree = TaskTree(task, three_layer(task, [["Pick the cup", "Place the cup"]]))
        return GenerationResult(tree=tree, fragment=tree, calls=[])


@contextlib.contextmanager
def scripted_pipeline() -> Iterator[None]:
    """``localbt run`` with ``_Scripted`` in place of the pipeline (no model, no encoder)."""
    import localbt.pipeline

    real = localbt.pipeline.Pipeline
    localbt.pipeline.Pipeline = _Scripted  # type: ignore[misc,assignment]
    try:
        yield
    finally:
        localbt.pipeline.Pipeline = real  # type: ignore[misc]


@contextlib.contextmanager
def sampled_graphviz() -> Iterator[None]:
    """``localbt run`` draws each job's ``tree.svg`` with a Graphviz ``dot`` process: 60-120 ms
    a job on this machine, most of a fuzzed batch's time. Inside, every picture still goes
    through the real DOT writer and its UTF-8 encoding (what a fuzzed name can break), and one
    in ``DOT_EVERY`` (chosen by the DOT text's CRC, so the same input always takes the same
    path) through the real ``dot`` too; the others write the DOT bytes as the picture. ``dot``'s
    own failures end in "no picture" by design (``runner._picture``), so what the properties see
    of a skipped ``dot`` is its time alone."""
    from localbt.formats import render

    real = render.render_image

    def draw(tree: Any, fmt: str) -> bytes:
        data = render.to_dot(tree).encode("utf-8")
        if zlib.crc32(data) % DOT_EVERY == 0:
            return real(tree, fmt)
        return data

    render.render_image = draw  # type: ignore[assignment]
    try:
        yield
    finally:
        render.render_image = real  # type: ignore[assignment]


def check_run_output(out: Path) -> dict[str, Any]:
    """A finished batch's folder: a complete summary, a complete folder per job that is ok, no
    partial folder left."""
    from localbt.batch import outdir

    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["done"] == summary["jobs"] == len(summary["results"])
    for result in summary["results"]:
        if result["status"] == "ok":
            folder = out / result["id"]
            assert folder.is_dir() and all((folder / n).is_file() for n in outdir.TREE_FILES)
    assert not [p for p in out.iterdir() if p.name.startswith((".partial-", ".old-"))]
    return summary


def check_jobs(item: tuple[str, str]) -> None:
    """``localbt run`` on a fuzzed jobs file: clean exit, output only inside ``--out``."""
    suffix, text = item
    with workdir() as d:
        jobs = d / f"jobs{suffix}"
        jobs.write_text(text, encoding="utf-8", errors="surrogatepass")
        before = snapshot(d)
        with scripted_pipeline(), sampled_graphviz():
            ran = cli(["run", str(jobs), "--out", str(d / "out"), "--quiet", "--source", SOURCE_ID])
        assert_only_changed(before, snapshot(d), "out")
        if (d / "out" / "summary.json").exists():
            summary = check_run_output(d / "out")
            assert (ran.code == 0) == (summary["failed"] == 0), ran


def fragment(task: str, answer: str) -> None:
    """The Phase-Step stage of ``generate`` (retrieval by ``--source``, the decode, best-of-k)
    with the fake decoder answering ``answer``: only a ``LocalBTError`` (one line) may leave it.
    Construction (grounding, expansion) needs the sentence encoder: ``test_fuzz_batch`` runs it."""
    from localbt.errors import LocalBTError
    from localbt.llm.fake import FakeDecoder
    from localbt.pipeline import Pipeline

    pipeline = Pipeline(decoder=FakeDecoder(lambda prompt: answer), kb_dir=tiny_kb())
    try:
        result = pipeline.fragment(task, source="one")
    except LocalBTError as exc:
        assert "\n" not in str(exc), exc
    else:
        from localbt.formats import treejson

        treejson.loads(treejson.dumps(result.fragment))


def check_answer(text: str) -> None:
    """A decoder answer: ``read_answer`` raises only ``DecodeError``; the Phase-Step stage with
    that answer ends in a tree that writes and reads back, or in one ``LocalBTError``."""
    from localbt.errors import DecodeError
    from localbt.generation.answer import read_answer

    try:
        phases, _ = read_answer(text)
    except DecodeError as exc:
        assert "\n" not in str(exc), exc
    else:
        assert all(step and isinstance(step, str) for phase in phases for step in phase)
    fragment("Make tea", text)


def check_task(text: str) -> None:
    """A task string with options: ``parse_task`` raises only ``UsageError``; the Phase-Step
    stage for it (the fake decoder answering) ends in a tree or in one ``LocalBTError``."""
    from localbt.errors import UsageError
    from localbt.taskspec import parse_task

    try:
        spec = parse_task(text)
    except UsageError as exc:
        assert "\n" not in str(exc), exc
    else:
        assert spec.core and "\n" not in spec.text and spec.text.isprintable()
    fragment(text, "Phase 1.\nStep 1. Pick the cup;\nStep 2. Place the cup.\n")


@contextlib.contextmanager
def fake_decoder(answer: Callable[[str], str]) -> Iterator[None]:
    """Every model name loads the scripted decoder (``localbt.llm.fake``), never a GGUF."""
    from localbt.llm import presets
    from localbt.llm.fake import FakeDecoder

    real = presets.load_decoder
    presets.load_decoder = lambda name=None, *, threads=None: FakeDecoder(answer)  # type: ignore[assignment]
    try:
        yield
    finally:
        presets.load_decoder = real  # type: ignore[assignment]


# --- the round trip and batches ----------------------------------------------------------------


def with_leaf_ids(root: Any) -> Any:
    """``root`` with the IDs export gives its leaves that have none."""
    from dataclasses import replace

    from localbt.formats.btcpp_nodes import assign_ids

    ids = assign_ids(root)

    def fill(node: Any) -> Any:
        if node.is_leaf:
            return node if node.id is not None else replace(node, id=ids[(node.type, node.name)])
        return replace(node, children=tuple(fill(c) for c in node.children))

    return fill(root)


def check_roundtrip(tree: Any) -> None:
    """A valid tree survives JSON -> XML -> JSON through ``validate`` and ``export`` (see
    ``tests/test_fuzz_roundtrip.py`` for what XML cannot carry); a second trip changes no byte."""
    from localbt.formats import treejson

    with workdir() as d:
        first, xml, back, xml2, back2 = (
            d / n for n in ("tree.json", "t.xml", "back.json", "t2.xml", "back2.json")
        )
        first.write_text(treejson.dumps(tree), encoding="utf-8")
        assert cli(["validate", str(first)]).code == 0
        assert cli(["export", str(first), "--to", "xml", "-o", str(xml)]).code == 0
        assert cli(["export", str(xml), "--to", "json", "-o", str(back)]).code == 0
        read = treejson.read_tree(back)
        assert read.root == with_leaf_ids(tree.root)
        if tree.root.name == tree.task and tree.root.name != tree.root.type:
            assert read.task == tree.task
        assert cli(["export", str(back), "--to", "xml", "-o", str(xml2)]).code == 0
        assert cli(["export", str(xml2), "--to", "json", "-o", str(back2)]).code == 0
        assert xml2.read_bytes() == xml.read_bytes() and back2.read_bytes() == back.read_bytes()


GOOD_ANSWER = "Phase 1.\nStep 1. Pick the cup;\nStep 2. Place the cup on the table.\n"
GOOD_JOBS = [
    {"id": "first", "task": "Make tea"},
    {"id": "second", "task": "Pick the cup", "expand": "none"},
    {"id": "third", "task": "Place the cup on the table"},
]
#: The fuzzed job's task starts with this, so the fake decoder knows which prompt is its.
FUZZED_MARK = "Zq fuzzed job"


def _batch(lines: list[str], answer: Callable[[str], str]) -> dict[str, Any]:
    """``localbt run`` in-process: the real pipeline, the fake decoder, the one-entry KB."""
    with workdir() as d:
        jobs = d / "jobs.jsonl"
        jobs.write_text("\n".join(lines) + "\n", encoding="utf-8", errors="surrogatepass")
        before = snapshot(d)
        with fake_decoder(answer), sampled_graphviz():
            ran = cli(
                [
                    "run",
                    str(jobs),
                    "--out",
                    str(d / "out"),
                    "--quiet",
                    "--source",
                    "one",
                    "--kb",
                    tiny_kb(),
                ]
            )
        assert_only_changed(before, snapshot(d), "out")
        summary = check_run_output(d / "out")
        assert (ran.code == 0) == (summary["failed"] == 0), ran
        return summary


def _good_jobs_ok(summary: dict[str, Any]) -> None:
    by_id = {r["id"]: r for r in summary["results"]}
    for job in GOOD_JOBS:
        assert by_id[job["id"]]["status"] == "ok", by_id[job["id"]]


def check_batch_line(item: tuple[str, int]) -> None:
    """A batch with one fuzzed line among good jobs finishes every good job."""
    line, at = item
    line = line.splitlines()[0] if line.splitlines() else ""
    lines = [json.dumps(j) for j in GOOD_JOBS]
    lines.insert(at, line)
    summary = _batch(lines, lambda prompt: GOOD_ANSWER)
    # A fuzzed line that takes a good job's id makes the later one a duplicate: not a loss.
    try:
        fuzzed = json.loads(line)
        fuzzed_id = fuzzed.get("id") if isinstance(fuzzed, dict) else None
    except (ValueError, RecursionError):
        fuzzed_id = None
    if fuzzed_id not in {j["id"] for j in GOOD_JOBS}:
        _good_jobs_ok(summary)


def check_batch_answer(item: tuple[str, str, int]) -> None:
    """A batch whose one fuzzed job has a fuzzed task, answered with a fuzzed text, finishes
    every other job."""
    answer, task, at = item
    lines = [json.dumps(j) for j in GOOD_JOBS]
    lines.insert(at, json.dumps({"id": "fuzzed", "task": f"{FUZZED_MARK} {task}"}))
    summary = _batch(lines, lambda prompt: answer if FUZZED_MARK in prompt else GOOD_ANSWER)
    _good_jobs_ok(summary)


def _trees() -> st.SearchStrategy[Any]:
    from tree_strategies import task_trees

    return task_trees()


BATCH_LINE = st.tuples(
    mutated(JOB_OBJ.map(json.dumps)) | st.text(max_size=40), st.integers(0, len(GOOD_JOBS))
)
BATCH_ANSWER = st.tuples(ANSWER, TASK, st.integers(0, len(GOOD_JOBS)))


@dataclass(frozen=True)
class Kind:
    """One input kind: its strategy and its check."""

    name: str
    strategy: st.SearchStrategy[Any]
    check: Callable[[Any], None]


KINDS: dict[str, Kind] = {
    k.name: k
    for k in (
        Kind("jobs", JOBS, check_jobs),
        Kind("tree-json", TREE_JSON, check_tree_json),
        Kind("tree-xml", TREE_XML, check_tree_xml),
        Kind("palette", PALETTE, check_palette),
        Kind("kb-add", KB_ENTRY, check_kb_add),
        Kind("kb-import", KB_XML, check_kb_import),
        Kind("answer", ANSWER, check_answer),
        Kind("task", TASK, check_task),
        Kind("roundtrip", st.deferred(_trees), check_roundtrip),
        Kind("batch-line", BATCH_LINE, check_batch_line),
        Kind("batch-answer", BATCH_ANSWER, check_batch_answer),
    )
}
#: Kinds that run construction, which grounds verbs with the sentence encoder.
ENCODER_KINDS = frozenset({"batch-line", "batch-answer"})
