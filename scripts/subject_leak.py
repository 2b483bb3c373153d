"""A lexical check of `localbt eval` results that does not use the sentence encoder.

The target-affinity measure and the decode-time off-target guard both use MiniLM, so a high
affinity is partly the guard agreeing with itself. This script measures something neither of
them looks at: the *subject leak rate*, the share of steps that name a content word of the
source task's own line ("wheel" from "Wheel assembly", "sandwich" from "Make a sandwich") that
the target task does not contain. Trees whose source task is the target are left out.

    .venv/bin/python scripts/subject_leak.py eval-out/results.json [more results.json ...]
"""

from __future__ import annotations

import json
import re
import sys
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from localbt.selection import same_task  # noqa: E402

_WORD = re.compile(r"[a-z0-9]+")
#: Words of a task line that name no subject.
_GENERIC = frozenset(
    "a an the and or of to in on at into onto with for by from up out off assembly assemble "
    "make do prepare pack load clean set build install manufacturing task phase phases".split()
)


def _stem(word: str) -> str:
    return word[:-1] if len(word) > 3 and word.endswith("s") and not word.endswith("ss") else word


def subject_words(source_task: str, target_task: str) -> set[str]:
    """Content words of the source task line that the target task line does not use."""
    target = {_stem(w) for w in _WORD.findall(target_task.lower())}
    return {
        _stem(w) for w in _WORD.findall(source_task.lower())
        if w not in _GENERIC and len(w) > 2 and _stem(w) not in target
    }


def leak_rate(steps: list[str], words: set[str]) -> float:
    if not steps:
        return 0.0
    hit = sum(1 for s in steps if words & {_stem(w) for w in _WORD.findall(s.lower())})
    return hit / len(steps)


def _flat(steps: object) -> list[str]:
    if isinstance(steps, list):
        return [x for s in steps for x in _flat(s)]
    return [steps] if isinstance(steps, str) else []


def main(paths: list[str]) -> int:
    if not paths:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    rows: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    for path in paths:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
        for tree in doc["trees"]:
            src = tree.get("source") or {}
            if not tree.get("parse_ok") or not src.get("task"):
                continue
            if same_task(src["task"], tree["task"]):
                continue
            words = subject_words(src["task"], tree["task"])
            rows[(path, tree["model"], tree["prompt"])].append(leak_rate(_flat(tree["steps"]), words))
    print("| results | model | prompt | trees | subject leak rate |")
    print("|---|---|---|---:|---:|")
    for (path, model, prompt), values in sorted(rows.items()):
        print(f"| {path} | {model} | {prompt} | {len(values)} | {sum(values) / len(values):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
