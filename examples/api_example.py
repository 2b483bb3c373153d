"""Generate a tree with the Python API, save it, and run it with stub leaves.

    .venv/bin/python examples/api_example.py "Make a cup of green tea" out/

Pass ``--fake`` to use a scripted decoder instead of the packaged model (what the test does).
"""

from __future__ import annotations

import sys
from pathlib import Path

from localbt import FakeDecoder, Pipeline, read_tree, render, tick, to_xml, write_tree

FAKE_ANSWER = "Phase 1.\nStep 1. Pick the cup;\nStep 2. Place the cup on the table.\n"


def main(argv: list[str]) -> int:
    fake = "--fake" in argv
    args = [a for a in argv if a != "--fake"]
    task, out = (args + ["Make a cup of green tea", "api-out"])[:2]
    pipeline = Pipeline(
        decoder=FakeDecoder(lambda prompt: FAKE_ANSWER) if fake else None, best_of=1, expand="none"
    )
    result = pipeline.generate(task)
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    write_tree(folder / "tree.json", result.tree)
    (folder / "tree.xml").write_text(to_xml(result.tree), encoding="utf-8")
    again = read_tree(folder / "tree.json")
    print(render(again, "ascii"))
    run = tick(again, engine="pytrees")
    print(
        f"source: {result.tree.source.id if result.tree.source else None}; "
        f"{len(result.calls)} LLM call(s); tick: {run.status}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
