"""The paper's ablation (section 4.3-4.4) with local models, plus the measures beyond it.

``run_eval`` crosses targets x prompts x models and measures every generated tree with
``localbt.metrics``. The prompts:

* ``ps-none``: the paper's non-Phase-Step prompt "Generate a [...] task in behavior tree",
  decoded *without* a grammar (free text), then read leniently by ``parse_free_text``: numbered
  or bulleted lines become Actions; phase-like headers (or a numbered item with indented
  sub-items) make a 3-layer tree, a plain list is a 2-layer tree (N_min = 0, as in the paper).
* ``ps-wheel`` / ``ps-desktop``: the Phase-Step prompt with the paper's sources, the KB entries
  ``wheel-assembly`` / ``desktop-assembly`` (Table 3, verbatim).
* ``auto``: the retrieval-selected source (paper 3.3).
* ``auto-kN`` (beyond the paper): the top-N retrieved sources each prompt one candidate and
  ``localbt.selection.best_of`` keeps the best by the quality measures.

Outputs (``write_outputs``): ``results.md`` (Tables 4 and 5 in the paper's layout with the
paper's text-davinci-003 and ChatGPT numbers beside ours, then the measures beyond the paper),
``results.json`` (the same numbers and every tree's measures), ``chart.png`` and ``calls.jsonl``
(every LLM call), and ``trees/<model>/<prompt>/<task>.json``.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from localbt import metrics
from localbt.errors import DecodeError, FormatError, LocalBTError, UsageError
from localbt.selection import same_task, same_task_first
from localbt.fsutil import atomic_write_bytes, atomic_write_text
from localbt.tree import Node, TaskTree, action, sequence

PAPER_PROMPTS: tuple[str, ...] = ("ps-none", "ps-wheel", "ps-desktop")
PROMPTS: tuple[str, ...] = (*PAPER_PROMPTS, "auto")
FIXED_SOURCES: Mapping[str, str] = {"ps-wheel": "wheel-assembly", "ps-desktop": "desktop-assembly"}
DOMAINS: tuple[str, ...] = ("assembly", "packaging", "cooking", "cleaning")
_AUTO_K = re.compile(r"^auto-k([1-9][0-9]?)$")

#: Paper Table 4 (all 30 targets) and Table 5 (the 15 assembly targets):
#: prompt -> model -> measures.
PAPER_TABLE4: Mapping[str, Mapping[str, Mapping[str, float]]] = {
    "ps-none": {"text-davinci-003": {"R": 0.12, "N_total": 5.67},
                "ChatGPT": {"R": 0.22, "N_total": 6.90}},
    "ps-wheel": {"text-davinci-003": {"R": 0.65, "N_total": 7.80},
                 "ChatGPT": {"R": 0.60, "N_total": 9.77}},
    "ps-desktop": {"text-davinci-003": {"R": 0.93, "N_total": 8.80},
                   "ChatGPT": {"R": 0.66, "N_total": 9.13}},
}
PAPER_TABLE5: Mapping[str, Mapping[str, Mapping[str, float]]] = {
    "ps-wheel": {"text-davinci-003": {"N_mate": 1.87, "N_total": 7.80},
                 "ChatGPT": {"N_mate": 3.20, "N_total": 10.80}},
    "ps-desktop": {"text-davinci-003": {"N_mate": 5.33, "N_total": 8.87},
                   "ChatGPT": {"N_mate": 5.73, "N_total": 10.00}},
}
PAPER_MODELS: tuple[str, ...] = ("text-davinci-003", "ChatGPT")

#: Goals of issue 7 for the default model with ``auto``: (measure, comparison, bound).
GOALS: tuple[tuple[str, str, float], ...] = (
    ("parse_rate", ">=", 1.0),
    ("tick_rate", ">=", 1.0),
    ("R", ">=", 0.90),
    ("source_copy_rate", "<=", 0.10),
    ("duplicate_step_rate", "<=", 0.05),
    ("target_affinity", ">=", 0.80),
)

#: Free-text (PS-none) answers are bounded so a rambling model cannot stall the run.
PS_NONE_MAX_TOKENS = 200
DEFAULT_TASKS_FILE = Path(__file__).resolve().parent / "data" / "eval_tasks.txt"


# --- tasks ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class EvalTask:
    """One evaluation target: ``id`` is ``NN-slug`` from its position in the file."""

    id: str
    domain: str
    task: str
    line: int


def _slug(text: str) -> str:
    words = re.findall(r"[a-z0-9]+", text.lower())
    return "-".join(words)[:40].strip("-") or "task"


def parse_tasks(text: str, *, source: str = "<tasks>") -> list[EvalTask]:
    """``<domain><TAB><task>`` lines (``#`` comments and blank lines skipped).

    A line without a tab is a task of domain ``other``. Unknown domains are kept (they are only
    labels), but the paper's Table 5 counts the ``assembly`` ones.
    """
    tasks: list[EvalTask] = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if "\t" in line:
            domain, _, task = line.partition("\t")
            domain, task = domain.strip().lower(), task.strip()
        else:
            domain, task = "other", line
        if not task:
            raise FormatError(f"{source}:{lineno}: a domain but no task")
        if not re.fullmatch(r"[a-z][a-z0-9_-]*", domain):
            raise FormatError(f"{source}:{lineno}: domain {domain!r} is not a lowercase slug")
        tasks.append(EvalTask(f"{len(tasks) + 1:02d}-{_slug(task)}", domain, task, lineno))
    if not tasks:
        raise FormatError(f"{source}: no tasks in the file")
    return tasks


def read_tasks(path: str | Path | None = None) -> list[EvalTask]:
    """The shipped 30 targets, or a tasks file of the same format."""
    p = Path(path) if path is not None else DEFAULT_TASKS_FILE
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise FormatError(f"{p}: cannot read the tasks file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise FormatError(f"{p}: the tasks file is not UTF-8") from None
    return parse_tasks(text, source=str(p))


def spread(tasks: Sequence[EvalTask], n: int) -> list[EvalTask]:
    """``n`` tasks evenly spread over ``tasks`` (deterministic; all of them if ``n`` >= len)."""
    if n >= len(tasks):
        return list(tasks)
    return [tasks[(i * len(tasks)) // n] for i in range(n)]


def parse_prompts(text: str) -> tuple[str, ...]:
    """``ps-none,ps-wheel,...`` -> a checked tuple (``auto-kN`` allowed, N in 1..99)."""
    names = tuple(dict.fromkeys(p.strip().lower() for p in text.split(",") if p.strip()))
    if not names:
        raise UsageError("--prompts lists no prompt")
    for name in names:
        if name not in PROMPTS and not _AUTO_K.match(name):
            raise UsageError(
                f"unknown prompt {name!r}: choose from {', '.join(PROMPTS)} or auto-kN (best of N)"
            )
    return names


# --- PS-none free text ---------------------------------------------------------------------

_HEADER = re.compile(
    r"^(?:#+\s*|\*\*)?(?:phase|stage|part|section|step group)\s*(\d+|[ivx]+)\b[\s.:)\-*]*(.*)$",
    re.I,
)
_MD_HEADER = re.compile(r"^#{1,6}\s+(.+)$")
_ITEM = re.compile(
    r"^(?:(?:step\s*)?\d+(?:\.\d+)*[.):]|[-*\u2022+]|\(\w\)|[a-z][.)])\s+(.+)$", re.I
)
_XML_NAME = re.compile(r"<\s*(?:Action|Condition)\b[^>]*\bname\s*=\s*\"([^\"]+)\"", re.I)
_MAX_STEP_CHARS = 120


def _clean_step(text: str) -> str:
    text = re.sub(r"[*_`]+", "", text).strip()
    text = re.sub(r"\s+", " ", text)
    text = text.strip(" :;.,-")
    return text[:_MAX_STEP_CHARS].rstrip()


def parse_free_text(text: str, task: str) -> Node | None:
    """Read a free-text answer into a tree, leniently; ``None`` when it has no steps at all.

    Numbered ("1.", "1)", "Step 1:") and bulleted ("-", "*", "•") lines are steps. A header line
    ("Phase 1: Preparation", "## Gather parts") or a list item followed by more-indented items
    opens a phase; with phases the tree has 3 layers, without them the steps hang straight
    under the root (a 2-layer tree, N_min = 0). XML-looking answers give their leaf names.
    """
    lines = [ln.rstrip() for ln in text.replace("\r\n", "\n").split("\n")]
    xml_names = [_clean_step(n) for n in _XML_NAME.findall(text)]
    if xml_names and not any(_ITEM.match(ln.strip()) for ln in lines):
        steps = [s for s in xml_names if s]
        return sequence(task, [action(s) for s in steps]) if steps else None

    items: list[tuple[int, str, bool]] = []  # (indent, text, is_header)
    for ln in lines:
        stripped = ln.strip()
        if not stripped:
            continue
        indent = len(ln) - len(ln.lstrip())
        m = _HEADER.match(stripped)
        if m:
            items.append((indent, _clean_step(m.group(2)) or f"Phase {m.group(1)}", True))
            continue
        m = _MD_HEADER.match(stripped)
        if m:
            items.append((indent, _clean_step(m.group(1)), True))
            continue
        m = _ITEM.match(stripped)
        if m:
            items.append((indent, _clean_step(m.group(1)), False))
    # A list item followed by a more-indented item is a phase header too.
    marked: list[tuple[str, bool]] = []
    for i, (indent, body, header) in enumerate(items):
        nxt = items[i + 1] if i + 1 < len(items) else None
        nested = nxt is not None and not header and not nxt[2] and nxt[0] > indent
        marked.append((body, header or nested))
    if not any(body for body, header in marked if not header):
        # No list at all: one step per non-empty sentence-like line (still a 2-layer tree).
        plain = [_clean_step(ln) for ln in lines if ln.strip()]
        plain = [p for p in plain if p and not p.lower().startswith("generate a")]
        return sequence(task, [action(p) for p in plain]) if plain else None
    if not any(header for _, header in marked):
        return sequence(task, [action(body) for body, _ in marked if body])
    phases: list[Node] = []
    current: list[Node] = []
    title: str | None = None
    loose: list[Node] = []

    def close() -> None:
        if title is not None and current:
            phases.append(sequence(title, current))

    for body, header in marked:
        if header:
            close()
            title, current = body or f"Phase {len(phases) + 1}", []
        elif body:
            (current if title is not None else loose).append(action(body))
    close()
    children: list[Node] = [*loose, *phases]
    return sequence(task, children) if children else None


# --- one tree ------------------------------------------------------------------------------


@dataclass
class TreeResult:
    """One generated tree and its measures (``tree`` is ``None`` when nothing parsed)."""

    model: str
    prompt: str
    task_id: str
    domain: str
    task: str
    parse_ok: bool
    tree: TaskTree | None
    measures: dict[str, Any]
    seconds: float
    calls: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        src = self.tree.source if self.tree is not None else None
        return {
            "model": self.model,
            "prompt": self.prompt,
            "task_id": self.task_id,
            "domain": self.domain,
            "task": self.task,
            "parse_ok": self.parse_ok,
            "source": None if src is None else {"id": src.id, "task": src.task,
                                                "score": src.score},
            "steps": None if self.tree is None else _phase_texts(self.tree.root),
            "measures": self.measures,
            "seconds": round(self.seconds, 3),
            "llm_calls": len(self.calls),
            "error": self.error,
        }


def _phase_texts(root: Node) -> list[list[str]] | list[str]:
    if root.children and all(not c.is_leaf for c in root.children):
        return [metrics.step_texts(c) for c in root.children]
    return metrics.step_texts(root)


@dataclass
class Context:
    """What every tree of a run shares: KB, retriever, encoder, grammar settings, judges."""

    kb: Any = None
    retriever: Any = None
    encoder: Any = None
    settings: Any = None
    primitive_judge: Callable[[str], bool] | None = None
    tick: bool = True
    #: Leave out KB entries whose task is the target itself, so ``auto`` is measured on new
    #: targets rather than look-ups (the shipped KB covers many evaluation targets).
    holdout: bool = False
    _errors: dict[str, str] = field(default_factory=dict)

    def get_kb(self) -> Any:
        if self.kb is None:
            from localbt.kb.store import load_kb

            self.kb = load_kb()
        return self.kb

    def get_retriever(self) -> Any:
        if self.retriever is None:
            from localbt.kb.retrieve import Retriever, get_retriever

            self.retriever = get_retriever() if self.kb is None else Retriever(self.kb)
            self.kb = self.retriever.kb
        return self.retriever

    def get_encoder(self) -> Any:
        if self.encoder is None:
            from localbt.embed import get_encoder

            self.encoder = get_encoder()
        return self.encoder

    def tick_ok(self, tree: TaskTree) -> bool | None:
        """BehaviorTree.CPP load-and-tick; ``None`` (noted) where the exporter is missing."""
        if not self.tick or "tick" in self._errors:
            return None
        try:
            return metrics.btcpp_tick_ok(tree)
        except ImportError as exc:
            self._errors["tick"] = f"BehaviorTree.CPP export unavailable: {exc}"
            return None

    def get_judge(self) -> Callable[[str], bool] | None:
        if self.primitive_judge is None and "primitive" not in self._errors:
            try:
                self.primitive_judge = metrics.primitive_judge()
            except (ImportError, LocalBTError) as exc:
                self._errors["primitive"] = str(exc)
        return self.primitive_judge


def measure(
    tree: TaskTree,
    *,
    task: str,
    domain: str,
    source: TaskTree | None,
    ctx: Context,
) -> dict[str, Any]:
    """Every measure of one parsed tree (``None`` where a measure does not apply)."""
    from localbt.taskspec import parse_task

    phases = parse_task(task).phases
    judge = ctx.get_judge()
    return {
        "R": metrics.structure_ratio(tree.root),
        "N_total": metrics.n_total(tree.root),
        "N_mate": metrics.n_mate(tree.root) if domain == "assembly" else None,
        "phases": sum(1 for c in tree.root.children if not c.is_leaf),
        "phase_compliance": metrics.phase_compliance(tree.root, phases),
        "duplicate_step_rate": metrics.duplicate_step_rate(tree.root),
        # Copying a source whose task *is* the target is the right answer, not a failure.
        "source_copy_rate": (
            None if source is None or same_task(source.task, task)
            else metrics.source_copy_rate(tree, source)
        ),
        "target_affinity": None if source is None else metrics.target_affinity(
            tree, task, source.task, ctx.get_encoder()
        ),
        "primitive_rate": None if judge is None else metrics.primitive_rate(tree, judge=judge),
        "tick_ok": ctx.tick_ok(tree),
    }




def _sources_for(prompt: str, task: str, ctx: Context) -> list[tuple[TaskTree, float | None]]:
    if prompt in FIXED_SOURCES:
        return [(ctx.get_kb().get(FIXED_SOURCES[prompt]), None)]
    from localbt.taskspec import parse_task

    spec = parse_task(task)
    m = _AUTO_K.match(prompt)
    k = 1 if prompt == "auto" else int(m.group(1)) if m else 1
    retriever = ctx.get_retriever()
    kb = ctx.get_kb()
    if prompt == "auto" and not ctx.holdout:
        tree, score = retriever.select(spec)
        return [(tree, float(score))]
    hits = retriever.search(spec.core, k=k + (8 if ctx.holdout else 0), normalize=False)
    picked = [
        (kb.get(entry_id), float(score))
        for entry_id, score in hits
        if not (ctx.holdout and same_task(kb.get(entry_id).task, task))
    ]
    # Without --holdout a KB tree of the target itself is the one answer (as in the pipeline).
    return picked[:k] if ctx.holdout else same_task_first(picked[:k], task)


def evaluate_one(decoder: Any, item: EvalTask, prompt: str, ctx: Context) -> TreeResult:
    """Generate one tree for ``item`` with ``prompt`` and measure it."""
    start_calls = len(getattr(decoder, "calls", []))
    started = time.perf_counter()
    tree: TaskTree | None = None
    source: TaskTree | None = None
    error: str | None = None
    try:
        if prompt == "ps-none":
            tree = _ps_none(decoder, item)
        else:
            tree, source = _phase_step(decoder, item, prompt, ctx)
    except (DecodeError, LocalBTError) as exc:
        error = str(exc)
    seconds = time.perf_counter() - started
    calls = [c.to_json() for c in getattr(decoder, "calls", [])[start_calls:]]
    for c in calls:
        c.update({"eval_prompt": prompt, "task_id": item.id})
    if tree is None:
        return TreeResult(decoder.model_id, prompt, item.id, item.domain, item.task, False, None,
                          {"tick_ok": False}, seconds, calls, error or "no steps in the answer")
    values = measure(tree, task=item.task, domain=item.domain, source=source, ctx=ctx)
    return TreeResult(decoder.model_id, prompt, item.id, item.domain, item.task, True, tree,
                      values, seconds, calls, None)


def _ps_none(decoder: Any, item: EvalTask) -> TaskTree | None:
    from localbt.prompts import ps_none_prompt

    done = decoder.complete(ps_none_prompt(item.task), grammar=None,
                            max_tokens=PS_NONE_MAX_TOKENS, purpose="ps-none")
    root = parse_free_text(done.text, item.task)
    return None if root is None else TaskTree(task=item.task, root=root)


def _phase_step(
    decoder: Any, item: EvalTask, prompt: str, ctx: Context
) -> tuple[TaskTree, TaskTree]:
    from localbt.generate import generate_fragment

    sources = _sources_for(prompt, item.task, ctx)
    candidates: list[tuple[TaskTree, TaskTree]] = []
    failures: list[str] = []
    for rank, (source, score) in enumerate(sources):
        try:
            frag = generate_fragment(item.task, source, decoder, settings=ctx.settings,
                                     score=None if score is None else round(score, 4))
        except DecodeError as exc:
            failures.append(f"{source.id}: {exc}")
            continue
        candidates.append((frag, source))
    if not candidates:
        raise DecodeError(f"{item.id}: no usable answer ({'; '.join(failures)})")
    if len(candidates) == 1:
        return candidates[0]
    from localbt.selection import Candidate, best_of

    from localbt.taskspec import parse_task

    ranked = best_of(
        [Candidate(tree=t, source=s, rank=i) for i, (t, s) in enumerate(candidates)],
        task=item.task,
        phases=parse_task(item.task).phases,
        encoder=ctx.get_encoder(),
    )
    return ranked.best.tree, ranked.best.source


# --- the run -------------------------------------------------------------------------------


@dataclass
class EvalReport:
    """All trees of a run, their summaries, and the determinism check."""

    results: list[TreeResult]
    summary: list[dict[str, Any]]
    determinism: dict[str, dict[str, Any]]
    meta: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {
            "format": "localbt.eval/1",
            "meta": self.meta,
            "paper": {"table4": PAPER_TABLE4, "table5": PAPER_TABLE5},
            "summary": self.summary,
            "determinism": self.determinism,
            "trees": [r.to_json() for r in self.results],
        }


def _tree_bytes(tree: TaskTree | None) -> str:
    if tree is None:
        return ""
    return json.dumps(_node_json(tree.root), sort_keys=True)


def _node_json(node: Node) -> dict[str, Any]:
    return {"t": node.type, "n": node.name, "c": [_node_json(c) for c in node.children]}


def run_eval(
    tasks: Sequence[EvalTask],
    prompts: Sequence[str],
    decoders: Sequence[Any],
    *,
    ctx: Context | None = None,
    determinism_sample: int = 3,
    progress: Callable[[TreeResult], None] | None = None,
) -> EvalReport:
    """Every (model, prompt, task); then ``determinism_sample`` jobs per model run again.

    Determinism compares the tree and the raw answers of the two runs byte for byte.
    """
    ctx = ctx or Context()
    results: list[TreeResult] = []
    determinism: dict[str, dict[str, Any]] = {}
    for decoder in decoders:
        mine: list[TreeResult] = []
        for prompt in prompts:
            for item in tasks:
                res = evaluate_one(decoder, item, prompt, ctx)
                mine.append(res)
                if progress:
                    progress(res)
        results.extend(mine)
        sample = _determinism_sample(mine, determinism_sample)
        same = 0
        for first in sample:
            item = next(t for t in tasks if t.id == first.task_id)
            again = evaluate_one(decoder, item, first.prompt, ctx)
            outputs_a = [c["output"] for c in first.calls]
            outputs_b = [c["output"] for c in again.calls]
            if _tree_bytes(first.tree) == _tree_bytes(again.tree) and outputs_a == outputs_b:
                same += 1
        determinism[decoder.model_id] = {
            "checked": len(sample),
            "identical": same,
            "jobs": [f"{r.prompt}/{r.task_id}" for r in sample],
        }
    meta = {
        "tasks": len(tasks),
        "prompts": list(prompts),
        "models": [d.model_id for d in decoders],
        "settings": _settings_json(ctx.settings),
        "holdout": ctx.holdout,
        "notes": dict(ctx._errors),
    }
    return EvalReport(results, summarize(results, determinism), determinism, meta)


def _determinism_sample(results: list[TreeResult], n: int) -> list[TreeResult]:
    """Spread over prompts: the first task of each prompt, then the second, ..."""
    by_prompt: dict[str, list[TreeResult]] = {}
    for r in results:
        by_prompt.setdefault(r.prompt, []).append(r)
    picked: list[TreeResult] = []
    depth = 0
    while len(picked) < n and any(depth < len(v) for v in by_prompt.values()):
        for rows in by_prompt.values():
            if depth < len(rows) and len(picked) < n:
                picked.append(rows[depth])
        depth += 1
    return picked


def _settings_json(settings: Any) -> Any:
    if settings is None:
        return None
    if hasattr(settings, "to_json"):
        return settings.to_json()
    from dataclasses import asdict, is_dataclass

    return asdict(settings) if is_dataclass(settings) else repr(settings)


def _rate(values: Iterable[Any]) -> float | None:
    vals = [bool(v) for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def summarize(
    results: Sequence[TreeResult], determinism: Mapping[str, Mapping[str, Any]] | None = None
) -> list[dict[str, Any]]:
    """One row per (model, prompt): the paper's averages and ours.

    Tree measures average over the trees that parsed; ``N_mate`` and ``N_total_assembly`` over
    the parsed assembly trees (the paper's Table 5); rates count every job.
    """
    rows: list[dict[str, Any]] = []
    keys: list[tuple[str, str]] = list(dict.fromkeys((r.model, r.prompt) for r in results))
    for model, prompt in keys:
        group = [r for r in results if r.model == model and r.prompt == prompt]
        ok = [r for r in group if r.parse_ok]
        asm = [r for r in ok if r.domain == "assembly"]

        def avg(key: str, rows_: Sequence[TreeResult] = ok) -> float | None:
            return metrics.mean([r.measures.get(key) for r in rows_])

        det = (determinism or {}).get(model, {})
        rows.append({
            "model": model,
            "prompt": prompt,
            "trees": len(group),
            "parse_rate": len(ok) / len(group) if group else None,
            "R": avg("R"),
            "N_total": avg("N_total"),
            "N_mate": avg("N_mate", asm),
            "N_total_assembly": avg("N_total", asm),
            "phase_compliance": _rate(r.measures.get("phase_compliance") for r in ok),
            "primitive_rate": avg("primitive_rate"),
            "source_copy_rate": avg("source_copy_rate"),
            "duplicate_step_rate": avg("duplicate_step_rate"),
            "target_affinity": avg("target_affinity"),
            "tick_rate": _rate(r.measures.get("tick_ok") for r in group),
            "seconds_per_tree": metrics.mean([r.seconds for r in group]),
            "determinism": (f"{det.get('identical', 0)}/{det.get('checked', 0)}"
                            if det else None),
        })
    return rows


def goals_met(row: Mapping[str, Any]) -> dict[str, bool | None]:
    """Each issue-7 goal for one summary row: met, missed, or ``None`` (not measured)."""
    out: dict[str, bool | None] = {}
    for key, op, bound in GOALS:
        value = row.get(key)
        if value is None:
            out[key] = None
        else:
            out[key] = value >= bound - 1e-9 if op == ">=" else value <= bound + 1e-9
    return out


# --- outputs -------------------------------------------------------------------------------


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


_PROMPT_LABEL = {"ps-none": "PS-none prompt", "ps-wheel": "PS-wheel prompt",
                 "ps-desktop": "PS-desktop prompt", "auto": "auto (retrieved source)"}


def _label(prompt: str) -> str:
    m = _AUTO_K.match(prompt)
    return f"best of {m.group(1)} retrieved" if m else _PROMPT_LABEL.get(prompt, prompt)


def markdown(report: EvalReport) -> str:
    """Tables 4 and 5 in the paper's layout with ours beside, then the measures beyond it."""
    rows = {(r["model"], r["prompt"]): r for r in report.summary}
    models = list(dict.fromkeys(r["model"] for r in report.summary))
    prompts = list(dict.fromkeys(r["prompt"] for r in report.summary))
    out: list[str] = []
    cols = [*PAPER_MODELS, *models]
    out.append("### Table 4: structure of the generated trees (all targets)\n")
    out.append("| prompt | " + " | ".join(f"{m} avg. R | {m} avg. N_total" for m in cols) + " |")
    out.append("|---|" + "---:|---:|" * len(cols))
    for p in prompts:
        cells = []
        for m in PAPER_MODELS:
            paper = PAPER_TABLE4.get(p, {}).get(m, {})
            cells += [_fmt(paper.get("R")), _fmt(paper.get("N_total"))]
        for m in models:
            r = rows.get((m, p), {})
            cells += [_fmt(r.get("R")), _fmt(r.get("N_total"))]
        out.append(f"| {_label(p)} | " + " | ".join(cells) + " |")
    out.append("")
    asm_prompts = [p for p in prompts if p != "ps-none"]
    if asm_prompts:
        out.append("### Table 5: part-mating operations (assembly targets)\n")
        out.append("| prompt | " + " | ".join(
            f"{m} avg. N_mate | {m} avg. N_total" for m in cols) + " |")
        out.append("|---|" + "---:|---:|" * len(cols))
        for p in asm_prompts:
            cells = []
            for m in PAPER_MODELS:
                paper = PAPER_TABLE5.get(p, {}).get(m, {})
                cells += [_fmt(paper.get("N_mate")), _fmt(paper.get("N_total"))]
            for m in models:
                r = rows.get((m, p), {})
                cells += [_fmt(r.get("N_mate")), _fmt(r.get("N_total_assembly"))]
            out.append(f"| {_label(p)} | " + " | ".join(cells) + " |")
        out.append("")
    out.append("### Beyond the paper\n")
    out.append("| model | prompt | trees | parse | BT.CPP tick | R | source copy | duplicates | "
               "target affinity | primitive | phase compliance | determinism | s/tree |")
    out.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in report.summary:
        out.append(
            f"| {r['model']} | {r['prompt']} | {r['trees']} | {_fmt(r['parse_rate'])} | "
            f"{_fmt(r['tick_rate'])} | {_fmt(r['R'])} | {_fmt(r['source_copy_rate'])} | "
            f"{_fmt(r['duplicate_step_rate'])} | {_fmt(r['target_affinity'])} | "
            f"{_fmt(r['primitive_rate'])} | {_fmt(r['phase_compliance'])} | "
            f"{_fmt(r['determinism'])} | {_fmt(r['seconds_per_tree'], 1)} |"
        )
    out.append("")
    auto_rows = [r for r in report.summary if r["prompt"].startswith("auto")]
    if auto_rows:
        out.append("### Goals (issue 7) for the retrieved-source prompts\n")
        out.append("| model | prompt | " + " | ".join(
            f"{k} {op} {b:g}" for k, op, b in GOALS) + " |")
        out.append("|---|---|" + "---|" * len(GOALS))
        for r in auto_rows:
            met = goals_met(r)
            cells = [
                f"{_fmt(r.get(k))} {'ok' if met[k] else ('–' if met[k] is None else 'MISS')}"
                for k, _, _ in GOALS
            ]
            out.append(f"| {r['model']} | {r['prompt']} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def write_chart(report: EvalReport, path: str | Path) -> Path:
    """A PNG: avg. R per prompt (paper models and ours), and our quality rates per prompt."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    prompts = list(dict.fromkeys(r["prompt"] for r in report.summary))
    models = list(dict.fromkeys(r["model"] for r in report.summary))
    rows = {(r["model"], r["prompt"]): r for r in report.summary}
    fig = Figure(figsize=(12, 5), dpi=100)
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.6]})
    series = [*PAPER_MODELS, *models]
    width = 0.8 / max(1, len(series))
    for i, name in enumerate(series):
        vals = []
        for p in prompts:
            if name in PAPER_MODELS:
                v = PAPER_TABLE4.get(p, {}).get(name, {}).get("R")
            else:
                v = rows.get((name, p), {}).get("R")
            vals.append(0.0 if v is None else float(v))
        ax1.bar([j + i * width for j in range(len(prompts))], vals, width, label=name)
    ax1.set_xticks([j + 0.4 - width / 2 for j in range(len(prompts))], prompts)
    ax1.set_ylim(0, 1.05)
    ax1.set_title("avg. structure ratio R")
    ax1.legend(fontsize=7)
    measures = ("source_copy_rate", "duplicate_step_rate", "target_affinity", "tick_rate")
    labels = [f"{m} {p}" for m in models for p in prompts]
    width2 = 0.8 / len(measures)
    for i, key in enumerate(measures):
        vals = []
        for m in models:
            for p in prompts:
                v = rows.get((m, p), {}).get(key)
                vals.append(0.0 if v is None else float(v))
        ax2.bar([j + i * width2 for j in range(len(labels))], vals, width2, label=key)
    ax2.set_xticks([j + 0.4 - width2 / 2 for j in range(len(labels))], labels, fontsize=7,
                   rotation=45, ha="right")
    ax2.set_ylim(0, 1.3)
    ax2.set_title("quality measures (ours)")
    ax2.legend(fontsize=7, ncol=4, loc="upper center")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return atomic_write_bytes(path, buf.getvalue())


def write_outputs(report: EvalReport, out: str | Path) -> dict[str, Path]:
    """results.md, results.json, chart.png, calls.jsonl and every tree under ``trees/``."""
    base = Path(out)
    base.mkdir(parents=True, exist_ok=True)
    written = {
        "markdown": atomic_write_text(base / "results.md", markdown(report) + "\n"),
        "json": atomic_write_text(
            base / "results.json", json.dumps(report.to_json(), indent=2, sort_keys=True) + "\n"
        ),
        "chart": write_chart(report, base / "chart.png"),
    }
    lines = [json.dumps(c, sort_keys=True) for r in report.results for c in r.calls]
    written["calls"] = atomic_write_text(base / "calls.jsonl", "".join(l + "\n" for l in lines))
    try:
        from localbt.export.treejson import dumps as dump_tree
    except ImportError:  # pragma: no cover - the formats package is part of localbt
        dump_tree = None
    for r in report.results:
        if r.tree is None:
            continue
        text = (dump_tree(r.tree) if dump_tree is not None
                else json.dumps(_node_json(r.tree.root), indent=2) + "\n")
        atomic_write_text(base / "trees" / _safe(r.model) / r.prompt / f"{r.task_id}.json", text)
    return written


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name) or "model"
