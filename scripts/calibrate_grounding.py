"""Print the grounding calibration table: per verb encoding, held-out precision/recall/F1 of the
primitive test on localbt/data/verbs_labeled.tsv, the threshold fitted on all rows, and what the
paper's 0.5 would give.

    .venv/bin/python scripts/calibrate_grounding.py [--folds 5] [--markdown]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from localbt.calibration import calibrate  # noqa: E402
from localbt.capabilities import DEFAULT_ENCODING, DEFAULT_THRESHOLD, ENCODINGS  # noqa: E402
from localbt.config import DEFAULT_VERBS  # noqa: E402
from localbt.ground import labeled_verbs, similarities  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = ap.parse_args(argv)
    rows = labeled_verbs()
    npos = sum(g for _, g in rows)
    print(f"labeled verbs: {len(rows)} ({npos} primitive, {len(rows) - npos} not); "
          f"L = {', '.join(DEFAULT_VERBS)}; {args.folds}-fold stratified CV")
    sep = " | " if args.markdown else "  "
    head = ["encoding", "CV P", "CV R", "CV F1", "threshold (all)", "all P", "all R", "all F1",
            "F1 at 0.5"]
    lines = [head]
    for enc in ENCODINGS:
        r = calibrate(rows, enc, capability=DEFAULT_VERBS, k=args.folds)
        lines.append([
            enc, f"{r.cv.precision:.3f}", f"{r.cv.recall:.3f}", f"{r.cv.f1:.3f}",
            f"{r.threshold:.4f}", f"{r.full.precision:.3f}", f"{r.full.recall:.3f}",
            f"{r.full.f1:.3f}", f"{r.paper.f1:.3f}",
        ])
    if args.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for line in lines[1:]:
            print("| " + sep.join(line) + " |")
    else:
        widths = [max(len(line[i]) for line in lines) for i in range(len(head))]
        for line in lines:
            print(sep.join(c.ljust(w) for c, w in zip(line, widths)))
    print(f"shipped default: encoding={DEFAULT_ENCODING} threshold={DEFAULT_THRESHOLD}")
    pairs = [("grab", "pick"), ("turn", "rotate"), ("carry", "move"), ("install", "place"),
             ("press", "push")]
    for enc in ("bare", DEFAULT_ENCODING):
        sims = similarities([a for a, _ in pairs], tuple(b for _, b in pairs), enc)
        shown = ", ".join(f"{a}/{b} {sims[i, i]:.2f}" for i, (a, b) in enumerate(pairs))
        print(f"angular similarity ({enc}): {shown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
