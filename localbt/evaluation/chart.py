"""``chart.png`` of a run: avg. R per prompt beside the paper's models, and our quality rates.

matplotlib is imported only when a chart is drawn (Agg backend, no timestamp in the PNG, so the
same report gives the same bytes).
"""

from __future__ import annotations

import io
from pathlib import Path

from localbt.errors import UsageError
from localbt.evaluation.paper import PAPER_MODELS, PAPER_TABLE4
from localbt.evaluation.results import EvalReport
from localbt.files import atomic_write_bytes

#: The rates of the right-hand panel, one bar each per (model, prompt).
CHART_MEASURES = ("source_copy_rate", "duplicate_step_rate", "target_affinity", "tick_rate")


def write_chart(report: EvalReport, path: str | Path) -> Path:
    """A PNG: avg. R per prompt (paper models and ours), and our quality rates per prompt."""
    try:
        import matplotlib
    except ImportError as exc:
        raise UsageError(
            f"the evaluation chart needs matplotlib ({exc}): pip install 'localbt[eval]'"
        ) from None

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
    labels = [f"{m} {p}" for m in models for p in prompts]
    width2 = 0.8 / len(CHART_MEASURES)
    for i, key in enumerate(CHART_MEASURES):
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
