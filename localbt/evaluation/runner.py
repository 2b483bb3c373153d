"""The paper's ablation (section 4.3-4.4) with local models, plus the measures beyond it.

``run_eval`` crosses targets x prompts x models and measures every generated tree with
``localbt.evaluation.measures`` and ``localbt.evaluation.checks``. Every Phase-Step job runs
through ``localbt.pipeline.Pipeline.fragment``, the retrieval and best-of-k that ``localbt
generate`` and ``localbt run`` use, so what is measured is what users run. The prompts
(``localbt.evaluation.tasks``):

* ``ps-none``: the paper's non-Phase-Step prompt "Generate a [...] task in behavior tree",
  decoded by the pipeline's decoder *without* a grammar (free text; it has no source, so it is
  not the pipeline's method), then read leniently by ``localbt.evaluation.freetext``: numbered
  or bulleted lines become Actions; phase-like headers (or a numbered item with indented
  sub-items) make a 3-layer tree, a plain list is a 2-layer tree (N_min = 0, as in the paper).
* ``ps-wheel`` / ``ps-desktop``: the Phase-Step prompt with the paper's sources, the KB entries
  ``wheel-assembly`` / ``desktop-assembly`` (Table 3, verbatim): the pipeline with that fixed
  source.
* ``auto``: the retrieved source (paper 3.3): the pipeline with best-of 1.
* ``auto-kN`` (beyond the paper): the pipeline with best-of N: the top-N retrieved sources each
  prompt one candidate and ``localbt.generation.selection.best_of`` keeps the best.

What is measured is the model's 3-layer fragment, before construction (grounding, expansion,
conditions): construction is measured on its own (docs/construction.md). A candidate whose
decode fails fails its job (as in the pipeline), recorded with ``parse_ok`` false and the error.
The report and its files are ``localbt.evaluation.report``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any

from localbt.encoder import get_encoder
from localbt.errors import LocalBTError
from localbt.evaluation import checks, measures
from localbt.evaluation.concepts import Concept, coverage
from localbt.evaluation.freetext import parse_free_text
from localbt.evaluation.report import summarize
from localbt.evaluation.results import EvalReport, TreeResult
from localbt.evaluation.tasks import FIXED_SOURCES, EvalTask, best_of_for
from localbt.generation.prompts import ps_none_prompt
from localbt.pipeline import DEFAULT_SOURCE_RANKING, FragmentResult, Pipeline
from localbt.taskspec import parse_task, task_key_of
from localbt.text import near_repeat_rate
from localbt.tree import Node, TaskTree, phase_compliance, step_texts

#: Free-text (PS-none) answers are bounded so a rambling model cannot stall the run.
PS_NONE_MAX_TOKENS = 200


@dataclass
class Context:
    """What every tree of a run shares: KB folder, encoder, grammar settings, judges, pipelines."""

    kb_dir: Path | None = None
    encoder: Any = None
    settings: Any = None
    primitive_judge: Callable[[str], bool] | None = None
    tick: bool = True
    #: Leave out KB entries whose task is the target itself, so ``auto`` is measured on new
    #: targets rather than look-ups (the shipped KB covers many evaluation targets).
    holdout: bool = False
    #: Reference concepts by lowercase task (``localbt.evaluation.concepts``): coverage is
    #: measured for the targets listed there.
    concepts: dict[str, tuple[Concept, ...]] = field(default_factory=dict)
    #: How the pipeline orders retrieved sources (``Pipeline(source_ranking=...)``).
    source_ranking: str = DEFAULT_SOURCE_RANKING
    _pipelines: dict[tuple[int, int], Pipeline] = field(default_factory=dict)

    def pipeline(self, decoder: Any, best_of: int) -> Pipeline:
        """The pipeline of ``decoder`` with ``best_of`` sources, made once per run."""
        key = (id(decoder), best_of)
        pipe = self._pipelines.get(key)
        if pipe is None or pipe.decoder is not decoder:
            pipe = Pipeline(kb_dir=self.kb_dir, settings=self.settings, decoder=decoder,
                            best_of=best_of, holdout=self.holdout,
                            source_ranking=self.source_ranking)
            self._pipelines[key] = pipe
        return pipe

    def get_encoder(self) -> Any:
        if self.encoder is None:
            self.encoder = get_encoder()
        return self.encoder

    def tick_ok(self, tree: TaskTree) -> bool | None:
        """BehaviorTree.CPP load-and-tick; ``None`` when ticking is switched off."""
        return checks.btcpp_tick_ok(tree) if self.tick else None

    def get_judge(self) -> Callable[[str], bool]:
        if self.primitive_judge is None:
            self.primitive_judge = checks.primitive_judge()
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
    spec = parse_task(task)
    wanted = ctx.concepts.get(task.strip().lower())
    return {
        "concept_coverage": None if wanted is None else coverage(tree, wanted),
        "near_repeat_rate": near_repeat_rate(step_texts(tree)),
        "R": measures.structure_ratio(tree.root),
        "N_total": measures.n_total(tree.root),
        "N_mate": measures.n_mate(tree.root) if domain == "assembly" else None,
        "phases": sum(1 for c in tree.root.children if not c.is_leaf),
        "phase_compliance": phase_compliance(tree.root, spec.phases),
        "duplicate_step_rate": measures.duplicate_step_rate(tree.root),
        # Copying a source whose task *is* the target is the right answer, not a failure.
        "source_copy_rate": (
            None if source is None or task_key_of(source.task) == spec.key
            else measures.source_copy_rate(tree, source)
        ),
        "target_affinity": None if source is None else measures.target_affinity(
            tree, task, source.task, ctx.get_encoder()
        ),
        "primitive_rate": checks.primitive_rate(tree, judge=ctx.get_judge()),
        "tick_ok": ctx.tick_ok(tree),
    }


def evaluate_one(decoder: Any, item: EvalTask, prompt: str, ctx: Context) -> TreeResult:
    """Generate one tree for ``item`` with ``prompt`` and measure it.

    An error of the job (a failed decode of any candidate included) is recorded, not raised:
    the result has ``parse_ok`` false and the error's text.
    """
    pipe = ctx.pipeline(decoder, best_of_for(prompt))
    start_calls = len(decoder.calls)
    started = time.perf_counter()
    tree: TaskTree | None = None
    source: TaskTree | None = None
    error: str | None = None
    try:
        if prompt == "ps-none":
            tree = _ps_none(pipe, item)
        else:
            found = _phase_step(pipe, item, prompt)
            tree, source = found.fragment, found.source
    except LocalBTError as exc:
        error = str(exc)
    seconds = time.perf_counter() - started
    calls = [c.to_json() for c in decoder.calls[start_calls:]]
    for c in calls:
        c.update({"eval_prompt": prompt, "task_id": item.id})
    if tree is None:
        return TreeResult(decoder.model_id, prompt, item.id, item.domain, item.task, False, None,
                          {"tick_ok": False}, seconds, calls, error or "no steps in the answer")
    values = measure(tree, task=item.task, domain=item.domain, source=source, ctx=ctx)
    return TreeResult(decoder.model_id, prompt, item.id, item.domain, item.task, True, tree,
                      values, seconds, calls, None)


def _ps_none(pipe: Pipeline, item: EvalTask) -> TaskTree | None:
    done = pipe.decoder.complete(ps_none_prompt(item.task), grammar=None,
                                 max_tokens=PS_NONE_MAX_TOKENS, purpose="ps-none")
    root = parse_free_text(done.text, item.task)
    return None if root is None else TaskTree(task=item.task, root=root)


def _phase_step(pipe: Pipeline, item: EvalTask, prompt: str) -> FragmentResult:
    """The pipeline's fragment: the prompt's fixed source, else its retrieval and best-of-k."""
    return pipe.fragment(item.task, source=FIXED_SOURCES.get(prompt))


# --- the run -------------------------------------------------------------------------------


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
        determinism[decoder.model_id] = _determinism(decoder, tasks, mine, determinism_sample, ctx)
    meta = {
        "tasks": len(tasks),
        "prompts": list(prompts),
        "models": [d.model_id for d in decoders],
        "settings": _settings_json(ctx.settings),
        "holdout": ctx.holdout,
    }
    return EvalReport(results, summarize(results, determinism), determinism, meta)


def _determinism(
    decoder: Any, tasks: Sequence[EvalTask], results: list[TreeResult], n: int, ctx: Context
) -> dict[str, Any]:
    """Run ``n`` of ``results`` again and count the identical ones (tree and raw answers)."""
    sample = _determinism_sample(results, n)
    same = 0
    for first in sample:
        item = next(t for t in tasks if t.id == first.task_id)
        again = evaluate_one(decoder, item, first.prompt, ctx)
        outputs_a = [c["output"] for c in first.calls]
        outputs_b = [c["output"] for c in again.calls]
        if _tree_bytes(first.tree) == _tree_bytes(again.tree) and outputs_a == outputs_b:
            same += 1
    return {"checked": len(sample), "identical": same,
            "jobs": [f"{r.prompt}/{r.task_id}" for r in sample]}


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


def _tree_bytes(tree: TaskTree | None) -> str:
    """The tree's shape and names as one string, for the byte-for-byte comparison."""
    if tree is None:
        return ""
    return json.dumps(_node_json(tree.root), sort_keys=True)


def _node_json(node: Node) -> dict[str, Any]:
    return {"t": node.type, "n": node.name, "c": [_node_json(c) for c in node.children]}


def _settings_json(settings: Any) -> Any:
    if settings is None:
        return None
    if hasattr(settings, "to_json"):
        return settings.to_json()
    return asdict(settings) if is_dataclass(settings) else repr(settings)
