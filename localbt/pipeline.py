"""Task text in, complete tree out: the method's steps wired together, each heavy part loaded once.

    task -> parse options -> retrieve top-k sources -> one Phase-Step fragment per source
         -> keep the best (``localbt.generation.selection``) -> ground / expand / add conditions
         -> the complete tree (``localbt.construction.construct``)

A ``Pipeline`` owns one decoder (one model) and shares the process-wide encoder and KB
retriever, so a batch of many jobs loads every model file once.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from localbt.construction import plan_check
from localbt.construction.capabilities import default_profile, load_profile, parse_verbs
from localbt.construction.construct import construct
from localbt.encoder import ENCODER_ID
from localbt.errors import KBError, UsageError
from localbt.generation.fragment import generate_fragment
from localbt.generation.grammar import MAX_PHASES
from localbt.generation.neighbours import NEIGHBOURS
from localbt.generation.reuse import reused_fragment
from localbt.generation.selection import Candidate, best_of, same_task_first
from localbt.generation.settings import GenerationSettings
from localbt.kb.retrieve import get_retriever
from localbt.kb.store import load_kb
from localbt.llm import presets
from localbt.llm.base import CallRecord, Decoder
from localbt.taskspec import TaskSpec, parse_task
from localbt.tree import TaskTree

#: Expansion strategy when none is asked for. Verb-restricted expansion (the paper's second
#: strategy, with the grammar's verb whitelist) makes every leaf primitive in one level; the
#: recursive strategy mostly gets repeats back from the packaged 270M model
#: (docs/construction.md), at several times the cost.
DEFAULT_EXPAND = "verbs"
#: Sub-steps of one expanded step. The packaged models fill whatever room the grammar gives
#: them, mostly with repeats; a pick-and-place decomposition needs two to four.
EXPANSION_STEPS = (2, 4)
#: How many retrieved sources are tried per task (best-of-k; docs/evaluation.md). One: with the
#: learned source ranker, adapting its first source covers more of a held-out task than the
#: best of three chosen by ``localbt.generation.selection`` (35 dev tasks 0.573 against 0.523),
#: in a third of the time (docs/retrieval.md, "Source choice").
DEFAULT_BEST_OF = 1
#: Best-of-k decodes only the sources retrieved within this cosine margin of the first one: a
#: source far below it is a different task, whose adaptation the small model invents.
SOURCE_MARGIN = 0.15
#: Scores are rounded before they are written, so that tree files do not carry float noise.
SCORE_DIGITS = 4
#: With ``holdout``, retrieval looks this many entries deeper, so that leaving out the task's own
#: tree (and any copy of it under another id) still leaves ``best_of`` sources.
HOLDOUT_MARGIN = 8

#: How retrieved sources are put in order: "learned" re-orders retrieval's first candidates by
#: what their procedures cover (``localbt.generation.source_ranker``), "retrieval" keeps the
#: hybrid similarity's order (docs/retrieval.md, "Source choice").
SOURCE_RANKINGS = ("learned", "retrieval")
DEFAULT_SOURCE_RANKING = "learned"

#: Receives progress as one line at a time (``localbt generate`` prints them on stderr).
ProgressHook = Callable[[str], None]


@dataclass
class GenerationResult:
    """The complete tree, the model's 3-layer fragment it grew from, and every LLM call."""

    tree: TaskTree
    fragment: TaskTree
    calls: list[CallRecord] = field(default_factory=list)
    construction: Any = None
    candidates: list[dict[str, Any]] = field(default_factory=list)
    #: The physical check of the constructed tree and what repair changed in it.
    plan: plan_check.PlanResult | None = None


@dataclass
class FragmentResult:
    """The model's 3-layer fragment, the source tree it was prompted with, and its LLM calls."""

    fragment: TaskTree
    source: TaskTree
    calls: list[CallRecord] = field(default_factory=list)
    candidates: list[dict[str, Any]] = field(default_factory=list)


def close_sources(
    sources: list[tuple[TaskTree, float | None]], margin: float = SOURCE_MARGIN
) -> list[tuple[TaskTree, float | None]]:
    """The retrieved sources worth a candidate: those within ``margin`` of the best score."""
    if len(sources) < 2 or sources[0][1] is None:
        return sources
    best = sources[0][1]
    return [pair for pair in sources if pair[1] is not None and pair[1] >= best - margin]


def ranked_sources(
    retriever: Any,
    spec: TaskSpec,
    found: list[tuple[TaskTree, float | None]],
    ranker: Any = None,
) -> list[tuple[TaskTree, float | None]]:
    """``found`` (retrieval's order, best first) with its first ``source_ranker.DEPTH``
    re-ordered by ``ranker`` (default: the shipped one); the scores stay retrieval's."""
    from localbt.generation.source_ranker import DEPTH, Retrieved, shipped_ranker

    head = found[:DEPTH]
    views = retriever.view_scores(spec.core, [t.id for t, _ in head])
    candidates = [Retrieved(t, s or 0.0, v) for (t, s), v in zip(head, views)]
    order = (ranker or shipped_ranker()).order(spec, candidates)
    return [head[i] for i in order] + found[DEPTH:]


def _call_reporter(progress: ProgressHook, first: int) -> Callable[[CallRecord], None]:
    """A decoder hook that numbers the calls from this pipeline on and reports each one."""
    count = first

    def report(call: CallRecord) -> None:
        nonlocal count
        count += 1
        progress(f"LLM call {count - first}: {call.purpose} ({call.completion_tokens} tokens, "
                 f"{call.seconds:.1f} s)")

    return report


class Pipeline:
    """One model, one knowledge base, one set of settings; ``generate`` is called per task.

    ``holdout`` leaves out of retrieval every KB entry whose task is the target itself, so that
    generation is measured on tasks the KB does not hold (``localbt eval --holdout``); a source
    named with ``source=`` is used as it is. ``reuse_same_task``: when retrieval finds an entry
    whose task *is* the target, its phases are the fragment, with no Phase-Step call (a source
    named with ``source=`` is always adapted by the model). ``progress`` hears of the model load
    and of every LLM call (its purpose and seconds) as they happen.
    """

    def __init__(
        self,
        model: str | None = None,
        kb_dir: str | os.PathLike[str] | None = None,
        threads: int | None = None,
        settings: GenerationSettings | None = None,
        *,
        decoder: Decoder | None = None,
        best_of: int = DEFAULT_BEST_OF,
        expand: str = DEFAULT_EXPAND,
        holdout: bool = False,
        reuse_same_task: bool = True,
        source_ranking: str = DEFAULT_SOURCE_RANKING,
        ranker: str | os.PathLike[str] | None = None,
        progress: ProgressHook | None = None,
    ) -> None:
        if best_of < 1:
            raise UsageError(f"best-of must be at least 1, got {best_of}")
        if source_ranking not in SOURCE_RANKINGS:
            raise UsageError(
                f"source ranking {source_ranking!r}: expected one of {', '.join(SOURCE_RANKINGS)}"
            )
        self.ranker_file = Path(ranker) if ranker is not None else None
        self._ranker: Any = None
        if self.ranker_file is not None:
            if source_ranking != "learned":
                raise UsageError("a ranker file is used only with source ranking 'learned'")
            from localbt.generation.source_ranker import load_ranker

            self._ranker = load_ranker(self.ranker_file)  # a bad file fails before the model loads
        if decoder is None:
            began = time.monotonic()
            decoder = presets.load_decoder(model, threads=threads)
            if progress is not None:  # after the load, so that a bad model is the only line
                progress(f"model {decoder.model_id} loaded ({time.monotonic() - began:.1f} s)")
        # The decoder is shared process-wide: a pipeline without progress silences it.
        decoder.on_call = None if progress is None else _call_reporter(progress, len(decoder.calls))
        self.decoder = decoder
        self._progress = progress
        self.model = model
        self.kb_dir = Path(kb_dir) if kb_dir is not None else None
        self.settings = settings or GenerationSettings()
        self.best_of = best_of
        self.expand = expand
        self.holdout = holdout
        self.reuse_same_task = reuse_same_task
        self.source_ranking = source_ranking
        self._kb_cache: Any = None

    # -- parts, loaded on first use -------------------------------------------------------

    def _kb(self) -> Any:
        """The knowledge base, read once per pipeline (a batch reads its files once)."""
        if self._kb_cache is None:

            self._kb_cache = load_kb(self.kb_dir)
        return self._kb_cache

    def _retriever(self) -> Any:

        return get_retriever(self.kb_dir)

    def describe(self) -> dict[str, Any]:
        """What a manifest needs to reproduce this pipeline's output."""


        model: dict[str, Any] = {
            "id": getattr(self.decoder, "model_id", str(self.model)),
            "prompting": getattr(self.decoder, "prompt_style", "completion"),
        }
        path = getattr(self.decoder, "path", None)
        if path is not None:

            model["file"] = Path(path).name
            model["sha256"] = presets.file_sha256(Path(path))
        adapter = getattr(self.decoder, "adapter", None)
        if adapter is not None:  # only then, so that plain models' manifests keep their bytes
            model["adapter"] = {"file": Path(adapter).name, "sha256": presets.file_sha256(Path(adapter))}
        described: dict[str, Any] = {
            "model": model,
            "threads": getattr(self.decoder, "threads", None),
            "seed": getattr(self.decoder, "seed", None),
            "temperature": 0.0,
            "settings": asdict(self.settings),
            "best_of": self.best_of,
            "expand": self.expand,
            "encoder": ENCODER_ID,
            "kb": {"path": str(self.kb_dir) if self.kb_dir else "kb/", "content_hash": self._kb().content_hash},
            "grammar": "localbt.grammar Phase-Step GBNF, built per request (sha256 per call in calls.jsonl)",
        }
        if self.holdout:  # only when set, so that the manifests of ordinary runs keep their bytes
            described["holdout"] = True
        if not self.reuse_same_task:
            described["reuse_same_task"] = False
        if self.source_ranking == "learned":
            from localbt.generation.source_ranker import SHIPPED_FILE, shipped_ranker_sha256

            described["source_ranking"] = (
                {"file": SHIPPED_FILE, "sha256": shipped_ranker_sha256()}
                if self.ranker_file is None
                else {"file": self.ranker_file.name, "sha256": presets.file_sha256(self.ranker_file)}
            )
        else:
            described["source_ranking"] = self.source_ranking
        return described

    # -- the method ------------------------------------------------------------------------

    def generate(
        self,
        task: str | TaskSpec,
        *,
        source: str | None = None,
        phases: int | None = None,
        expand: str | None = None,
        verbs: str | tuple[str, ...] | None = None,
        profile: str | None = None,
        repair: bool | None = None,
    ) -> GenerationResult:
        """The complete tree of ``task``. ``source`` (a KB id) skips retrieval; ``phases``
        fixes the phase count; ``expand``/``verbs``/``profile`` set the construction;
        ``repair=False`` keeps a tree whose steps cannot run where they stand as it is
        (``localbt.construction.plan_check``; the violations are recorded either way).
        ``task`` is parsed here unless it comes parsed; every later stage is handed the spec."""
        spec = task if isinstance(task, TaskSpec) else parse_task(task)
        phases = self._check_phases(spec, phases)
        robot = self._profile(profile, verbs)
        first_call = len(self.decoder.calls)
        fragment, source_tree, candidates = self._best_fragment(spec, source, phases)
        strategy = expand or self.expand
        if spec.verbs and strategy == "recursive":
            # The task already restricts the verbs: its fragment is built from them.
            strategy = "none"

        chosen_score = fragment.source.score if fragment.source is not None else None
        built = construct(
            fragment,
            source=source_tree,
            decoder=self.decoder,
            profile=robot,
            strategy=strategy,
            steps=EXPANSION_STEPS,
            settings=self.settings.for_source(chosen_score),
        )
        calls = list(self.decoder.calls[first_call:])
        plan = plan_check.review(built.tree.root, built.palette, fix=repair is not False)
        extra = {**built.tree.extra, "plan": plan.figures(built.palette)}
        return GenerationResult(
            tree=replace(built.tree, root=plan.root, extra=extra),
            fragment=fragment,
            calls=calls,
            construction=built,
            candidates=candidates,
            plan=plan,
        )

    def fragment(
        self, task: str | TaskSpec, *, source: str | None = None, phases: int | None = None
    ) -> FragmentResult:
        """The 3-layer fragment ``generate`` grows its tree from, without construction: the same
        retrieval and best-of-k, nothing grounded or expanded (what ``localbt eval`` measures)."""
        spec = task if isinstance(task, TaskSpec) else parse_task(task)
        phases = self._check_phases(spec, phases)
        first_call = len(self.decoder.calls)
        fragment, source_tree, candidates = self._best_fragment(spec, source, phases)
        calls = list(self.decoder.calls[first_call:])
        return FragmentResult(fragment, source_tree, calls, candidates)

    def forget_calls(self) -> None:
        """Drop the decoder's record of the calls made so far. ``generate`` returns each task's
        calls in its result; a batch calls this after every job so that the record (prompts
        and grammars of every call) does not grow with the batch."""
        self.decoder.calls.clear()

    def _check_phases(self, spec: TaskSpec, phases: int | None) -> int | None:
        if phases is None:
            return None
        if not 1 <= phases <= MAX_PHASES:
            raise UsageError(f"--phases {phases} must be 1..{MAX_PHASES}")
        if spec.phases is not None and spec.phases != phases:
            raise UsageError(f"task {spec.text!r} asks for {spec.phases} phases but --phases says {phases}")
        return phases

    def _profile(self, profile: str | None, verbs: str | tuple[str, ...] | None) -> Any:

        robot = load_profile(profile) if profile else default_profile()
        if verbs:
            robot = robot.with_verbs(parse_verbs(verbs) if isinstance(verbs, str) else tuple(verbs))
        return robot

    def _sources(
        self, spec: TaskSpec, source: str | None, own: frozenset[str]
    ) -> tuple[list[tuple[TaskTree, float | None]], list[TaskTree]]:
        """The sources to prompt with (best first), and the procedures retrieved for the task
        that the step guard asks about the source's words (``localbt.generation.neighbours``).
        ``own``: the ids of the task's own KB entries."""
        kb = self._kb()
        if source is not None:
            return [(kb.get(source), None)], []

        depth = max(self.best_of, NEIGHBOURS) + (HOLDOUT_MARGIN if self.holdout else 0)
        began = time.monotonic()
        ranked = self._retriever().search(spec.core, depth, normalize=False)
        found = [(kb.get(entry_id), round(score, SCORE_DIGITS)) for entry_id, score in ranked]
        if self.holdout:
            found = [pair for pair in found if pair[0].id not in own]
            if not found:
                raise KBError(f"holdout: no KB entry other than {spec.text!r} in the top {depth}")
        neighbours = [tree for tree, _ in found[:NEIGHBOURS]]
        sources = found[: self.best_of]
        if self._progress is not None:  # the first search loads the sentence encoder
            trees = "tree" if len(sources) == 1 else "trees"
            self._progress(f"retrieved {len(sources)} source {trees} ({time.monotonic() - began:.1f} s)")
        if not self.holdout:
            # The task's own procedure anywhere in the retrieved list is the answer (best-of 1
            # must not lose an own entry that retrieval ranked second).
            mine = same_task_first(found, own)
            if len(mine) == 1 and mine[0][0].id in own:
                return mine, neighbours
        if self.source_ranking == "learned":
            # No procedure of the task itself: the learned ranker picks which of retrieval's
            # first candidates to adapt; the similarity margin is retrieval's judgement, so it
            # does not apply to the ranker's choice (measured: docs/retrieval.md).
            return self._ranked(spec, found)[: self.best_of], neighbours
        return close_sources(sources), neighbours

    def _ranked(
        self, spec: TaskSpec, found: list[tuple[TaskTree, float | None]]
    ) -> list[tuple[TaskTree, float | None]]:
        """``found`` re-ordered by this pipeline's source ranker."""
        return ranked_sources(self._retriever(), spec, found, self._ranker)

    def _best_fragment(
        self, spec: TaskSpec, source: str | None, phases: int | None
    ) -> tuple[TaskTree, TaskTree, list[dict[str, Any]]]:
        """One fragment per source, the best kept. A candidate whose decode fails raises its
        ``DecodeError`` and so fails the task: the other candidates are not a silent fallback,
        so what is measured (``localbt eval``) is what a user gets. The decoder's adapter is
        left as the chosen source wants it (``GenerationSettings.adapter_for``), for the
        expansion calls that follow."""
        own = frozenset(self._kb().entries_of(spec))
        sources, neighbours = self._sources(spec, source, own)
        if source is None and self.reuse_same_task and sources[0][0].id in own:
            # Retrieval found the task's own procedure (never under holdout): it is the answer.
            reused = reused_fragment(spec, sources[0][0], phases=phases, score=sources[0][1])
            if reused is not None:
                if self._progress is not None:
                    self._progress(
                        f"the knowledge base holds this task ({sources[0][0].id}): "
                        "its steps are used as they are"
                    )
                self.decoder.set_adapter(self.settings.adapter_for(sources[0][1]))
                return reused, sources[0][0], []
        fragments = []
        for src, score in sources:
            self.decoder.set_adapter(self.settings.adapter_for(score))
            fragments.append(
                generate_fragment(
                    spec,
                    src,
                    self.decoder,
                    phases=phases,
                    settings=self.settings.for_source(score),
                    score=score,
                    neighbours=neighbours,
                    own_source=src.id in own,
                )
            )
        if len(fragments) == 1:
            self._note_adapted(sources[0], source, own)
            return fragments[0], sources[0][0], []

        ranked = best_of(
            [Candidate(tree, src, rank) for rank, (tree, (src, _)) in enumerate(zip(fragments, sources))],
            task=spec,
            phases=phases if phases is not None else spec.phases,
        )
        candidates = [
            {"source": src.id, "score": round(s.total, SCORE_DIGITS), "chosen": i == ranked.index}
            for i, ((src, _), s) in enumerate(zip(sources, ranked.scores))
        ]
        chosen = ranked.best.tree
        chosen = replace(chosen, extra={**chosen.extra, "candidates": candidates})
        self._note_adapted(sources[ranked.index], source, own)
        self.decoder.set_adapter(self.settings.adapter_for(sources[ranked.index][1]))
        return chosen, sources[ranked.index][0], candidates

    def _note_adapted(
        self, chosen: tuple[TaskTree, float | None], named: str | None, own: frozenset[str]
    ) -> None:
        """Tell the user that the tree is another task's procedure adapted (retrieval found no
        entry of the task): its content is what that procedure says, so it wants reading."""
        tree, score = chosen
        if self._progress is None or named is not None or tree.id in own:
            return
        similarity = f", similarity {score:.2f}" if score is not None else ""
        self._progress(
            f"no procedure of this task in the knowledge base: adapted {tree.task!r} "
            f"({tree.id}{similarity}); read the steps before use, or add the task's own "
            "procedure (localbt kb add)"
        )
