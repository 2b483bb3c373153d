"""The figures of a run: summary rows per (model, prompt), the issue-7 goals, and the files.

``write_outputs`` writes ``results.md`` (the paper's Tables 4 and 5 with its text-davinci-003 and
ChatGPT numbers beside ours, then the measures beyond the paper), ``results.json``,
``chart.png``, ``calls.jsonl`` (every LLM call) and ``trees/<model>/<prompt>/<task>.json``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from localbt.evaluation.chart import write_chart
from localbt.evaluation.measures import mean
from localbt.evaluation.paper import PAPER_MODELS, PAPER_TABLE4, PAPER_TABLE5
from localbt.evaluation.results import EvalReport, TreeResult
from localbt.evaluation.tasks import AUTO_K
from localbt.files import atomic_write_text
from localbt.formats.treejson import dumps as dump_tree

#: Goals of issue 7 for the default model with ``auto``: (measure, comparison, bound).
GOALS: tuple[tuple[str, str, float], ...] = (
    ("parse_rate", ">=", 1.0),
    ("tick_rate", ">=", 1.0),
    ("R", ">=", 0.90),
    ("source_copy_rate", "<=", 0.10),
    ("duplicate_step_rate", "<=", 0.05),
    ("target_affinity", ">=", 0.80),
)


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
            return mean([r.measures.get(key) for r in rows_])

        det = (determinism or {}).get(model, {})
        rows.append({
            "model": model,
            "prompt": prompt,
            "trees": len(group),
            "parse_rate": len(ok) / len(group) if group else None,
            # Content first: the share of the task's key actions and parts the trees contain,
            # over the parsed trees of targets that have reference concepts.
            "concept_coverage": avg("concept_coverage"),
            "near_repeat_rate": avg("near_repeat_rate"),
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
            "seconds_per_tree": mean([r.seconds for r in group]),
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


# --- results.md ----------------------------------------------------------------------------


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


_PROMPT_LABEL = {"ps-none": "PS-none prompt", "ps-wheel": "PS-wheel prompt",
                 "ps-desktop": "PS-desktop prompt", "auto": "auto (retrieved source)"}


def _label(prompt: str) -> str:
    m = AUTO_K.match(prompt)
    return f"best of {m.group(1)} retrieved" if m else _PROMPT_LABEL.get(prompt, prompt)


def _beside_paper(
    title: str,
    paper: Mapping[str, Mapping[str, Mapping[str, float]]],
    measures: tuple[str, str],
    ours: tuple[str, str],
    prompts: Sequence[str],
    rows: Mapping[tuple[str, str], Mapping[str, Any]],
    models: Sequence[str],
) -> list[str]:
    """One of the paper's tables: its two models' ``measures``, then ours (row keys ``ours``)."""
    cols = [*PAPER_MODELS, *models]
    out = [f"### {title}\n",
           "| prompt | " + " | ".join(
               f"{m} avg. {measures[0]} | {m} avg. {measures[1]}" for m in cols) + " |",
           "|---|" + "---:|---:|" * len(cols)]
    for p in prompts:
        cells = []
        for m in PAPER_MODELS:
            figures = paper.get(p, {}).get(m, {})
            cells += [_fmt(figures.get(k)) for k in measures]
        for m in models:
            r = rows.get((m, p), {})
            cells += [_fmt(r.get(k)) for k in ours]
        out.append(f"| {_label(p)} | " + " | ".join(cells) + " |")
    out.append("")
    return out


def markdown(report: EvalReport) -> str:
    """Tables 4 and 5 in the paper's layout with ours beside, then the measures beyond it."""
    rows = {(r["model"], r["prompt"]): r for r in report.summary}
    models = list(dict.fromkeys(r["model"] for r in report.summary))
    prompts = list(dict.fromkeys(r["prompt"] for r in report.summary))
    out = _beside_paper("Table 4: structure of the generated trees (all targets)", PAPER_TABLE4,
                        ("R", "N_total"), ("R", "N_total"), prompts, rows, models)
    asm_prompts = [p for p in prompts if p != "ps-none"]
    if asm_prompts:
        out += _beside_paper("Table 5: part-mating operations (assembly targets)", PAPER_TABLE5,
                             ("N_mate", "N_total"), ("N_mate", "N_total_assembly"),
                             asm_prompts, rows, models)
    out.append("### Beyond the paper\n")
    out.append("| model | prompt | concept coverage | near repeats | trees | parse | BT.CPP tick | R | "
               "source copy | duplicates | target affinity | primitive | phase compliance | "
               "determinism | s/tree |")
    out.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in report.summary:
        out.append(
            f"| {r['model']} | {r['prompt']} | {_fmt(r.get('concept_coverage'))} | "
            f"{_fmt(r.get('near_repeat_rate'))} | {r['trees']} | {_fmt(r['parse_rate'])} | "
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


# --- the files -----------------------------------------------------------------------------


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
    written["calls"] = atomic_write_text(base / "calls.jsonl", "".join(line + "\n" for line in lines))
    for r in report.results:
        if r.tree is not None:
            path = base / "trees" / _safe(r.model) / r.prompt / f"{r.task_id}.json"
            atomic_write_text(path, dump_tree(r.tree))
    return written


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name) or "model"
