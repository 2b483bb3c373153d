"""The paper's case study (section 4.2), run for real with the packaged default model.

1. "Desktop assembly" prompted with the wheel-assembly source -> the 3-layer fragment;
2. grounding scores of every step against L;
3. recursive expansion of the non-primitive steps, Fallback + Condition nodes -> complete tree
   (picture in docs/img/case-study.png);
4. the same construction applied to the paper's own GPT-3 fragment (Table 3), so expansion and
   Fallback + Condition are shown even when the local model's fragment needs none
   (picture in docs/img/case-study-paper.svg: a PNG of its 228 nodes is a megabyte);
5. "Install CPU in desktop in 1 phase, only use the following verb: pick, drop, push, pull,
   rotate, move, place" (paper Table 4), with the grammar's verb whitelist.

Writes docs/case-study.md; every LLM call's prompt and answer are included, and both completed
trees as ``localbt.tree/1`` JSON (sections 7 and 8). ``--pictures-only`` redraws the two pictures
from those JSON sections, without the model (after a change to ``localbt.formats.render``).

    .venv/bin/python scripts/case_study.py [--model NAME] [--depth 3] [--out docs/case-study.md]
    .venv/bin/python scripts/case_study.py --pictures-only
"""

from __future__ import annotations

import argparse
import platform
import re
import time
from pathlib import Path

from localbt.config import DEFAULT_EXPAND_DEPTH, DEFAULT_VERBS, REPO_DIR
from localbt.construction.capabilities import default_profile
from localbt.construction.construct import ConstructionResult, construct
from localbt.construction.grounding import ground_step
from localbt.files import atomic_write_bytes, atomic_write_text
from localbt.formats.phasestep import render_tree
from localbt.formats.render import ascii_tree, render_image
from localbt.formats.treejson import dumps, loads
from localbt.generation.fragment import generate_fragment
from localbt.kb.store import load_kb
from localbt.llm.presets import load_decoder
from localbt.taskspec import parse_task
from localbt.tree import TaskTree, three_layer

#: text-davinci-003's fragment for "Desktop assembly" (paper Table 3).
GPT3_FRAGMENT = [
    ["Place the desktop on a flat surface", "Connect the power cable to the power supply"],
    ["Attach the CPU to the motherboard", "Connect the CPU fan to the motherboard",
     "Secure the CPU with screws"],
    ["Connect the RAM to the motherboard", "Secure the RAM with screws",
     "Connect the graphics card to the motherboard"],
    ["Connect the hard drive to the motherboard", "Secure the hard drive with screws",
     "Connect all cables to their respective ports on the motherboard"],
]

CPU_TASK = (
    "Install CPU in desktop in 1 phase, only use the following verb: "
    "pick, drop, push, pull, rotate, move, place"
)


def _fence(text: str) -> str:
    return "```\n" + text.rstrip("\n") + "\n```\n"


def _grounding_table(result: ConstructionResult, depth: int | None = 0) -> str:
    rows = ["| step | verb | object | extra | closest verb of L | Sim | primitive | decision |",
            "|---|---|---|---|---|---|---|---|"]
    for r in result.steps:
        if depth is not None and r.depth != depth:
            continue
        g = ground_step(r.step)
        decision = r.how + (f" ({r.note})" if r.note else "")
        if r.condition:
            decision += f"; Condition \"{r.condition}\""
        rows.append(
            f"| {'&nbsp;' * 4 * r.depth}{r.step} | {g.verb} | {g.object or '-'} | "
            f"{g.extra or '-'} | {r.best_verb} | {r.score:.3f} | {'yes' if r.primitive else 'no'} "
            f"| {decision} |"
        )
    return "\n".join(rows) + "\n"


#: The pictures, beside the Markdown file, and the sections whose JSON tree each one draws.
PICTURES = (("case-study.png", "## 7. "), ("case-study-paper.svg", "## 8. "))
_ALT = ("complete Desktop assembly tree", "the GPT-3 fragment completed")


def _draw(tree: TaskTree, path: Path, alt: str = "") -> str:
    """Write the picture of ``tree`` at ``path``; the Markdown line that shows it."""
    try:
        atomic_write_bytes(path, render_image(tree, path.suffix[1:]))
    except Exception as exc:  # noqa: BLE001 - a missing Graphviz must not lose the run
        return f"(no picture: {exc})\n"
    return f"![{alt}](img/{path.name})\n"


def redraw(out: Path) -> None:
    """Redraw the pictures from the JSON trees the Markdown file already holds."""
    text = out.read_text(encoding="utf-8")
    for name, heading in PICTURES:
        section = text.split("\n" + heading, 1)[1].split("\n## ", 1)[0]
        block = re.search(r"```\n(\{.*?\n\})\n```", section, re.S)
        if block is None:
            raise SystemExit(f"{out}: section {heading.strip()} holds no JSON tree")
        _draw(loads(block.group(1), source=f"{out} {heading.strip()}"), out.parent / "img" / name)
        print(f"drew {out.parent / 'img' / name}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="run the paper's case study with a local model")
    ap.add_argument("--model", default=None, help="model preset or GGUF path (default: packaged)")
    ap.add_argument("--depth", type=int, default=DEFAULT_EXPAND_DEPTH, help="expansion depth limit")
    ap.add_argument("--out", default=str(REPO_DIR / "docs" / "case-study.md"))
    ap.add_argument("--pictures-only", action="store_true",
                    help="redraw the pictures from the trees in --out; no model")
    args = ap.parse_args(argv)
    if args.pictures_only:
        redraw(Path(args.out))
        return 0

    t_all = time.perf_counter()
    decoder = load_decoder(args.model)
    source = load_kb().get("wheel-assembly")
    profile = default_profile()

    t0 = time.perf_counter()
    fragment = generate_fragment(parse_task("Desktop assembly"), source, decoder)
    t_frag = time.perf_counter() - t0
    n_frag_calls = len(decoder.calls)

    t0 = time.perf_counter()
    complete = construct(
        fragment, source=source, decoder=decoder, profile=profile, strategy="recursive",
        depth_limit=args.depth,
    )
    t_expand = time.perf_counter() - t0
    n_expand_calls = len(decoder.calls) - n_frag_calls

    t0 = time.perf_counter()
    c_paper = len(decoder.calls)
    paper = construct(
        TaskTree("Desktop assembly", three_layer("Desktop assembly", GPT3_FRAGMENT)),
        source=source, decoder=decoder, profile=profile, strategy="recursive",
        depth_limit=args.depth,
    )
    t_paper = time.perf_counter() - t0
    paper_calls = decoder.calls[c_paper:]

    t0 = time.perf_counter()
    cpu_fragment = TaskTree("Install CPU in desktop",
                            three_layer("Install CPU in desktop", [["Install CPU in desktop"]]))
    cpu = construct(cpu_fragment, source=source, decoder=decoder, profile=profile,
                    strategy="verbs")
    t_cpu = time.perf_counter() - t0
    cpu_steps = [r for r in cpu.steps if r.depth == 1]
    cpu_call = decoder.calls[-1]

    out = Path(args.out)
    picture = _draw(complete.tree, out.parent / "img" / PICTURES[0][0], _ALT[0])
    picture_paper = _draw(paper.tree, out.parent / "img" / PICTURES[1][0], _ALT[1])

    cmd = ".venv/bin/python scripts/case_study.py" + (
        f" --depth {args.depth}" if args.depth != DEFAULT_EXPAND_DEPTH else "") + (
        f" --model {args.model}" if args.model else "")
    s = complete.summary()
    md: list[str] = []
    md.append("# Case study: Desktop assembly, run for real\n")
    md.append(
        "The paper's full-process demonstration (Cao & Lee, section 4.2, Tables 3 and 4) with the "
        f"packaged local model `{decoder.model_id}` through llama.cpp, greedy, offline. "
        "Everything below was produced by this command (it writes this file):\n"
    )
    md.append(_fence(cmd))
    md.append(
        f"Timings: fragment {t_frag:.0f} s, recursive expansion {t_expand:.0f} s "
        f"({n_expand_calls} calls), the paper's fragment {t_paper:.0f} s ({len(paper_calls)} "
        f"calls), verb-restricted expansion {t_cpu:.0f} s, total "
        f"{time.perf_counter() - t_all:.0f} s on {platform.machine()} ({decoder.threads} llama.cpp "
        "threads, nothing else running).\n"
    )
    md.append("## 1. Phase-Step prompt -> 3-layer fragment\n")
    md.append("Source task chosen: `wheel-assembly` (the paper's). The prompt and answer:\n")
    first = decoder.calls[0]
    md.append(_fence(first.prompt + first.output))
    md.append("The fragment as Phase-Step text:\n")
    md.append(_fence(render_tree(fragment.root)))
    md.append("## 2. Grounding scores\n")
    md.append(
        f"Each step read into verb / object / extra specification (`localbt.construction.grounding`), then the "
        f"paper's angular similarity Sim = 1 - 2*arccos(cos)/pi between the verb and each verb of "
        f"L = {{{', '.join(DEFAULT_VERBS)}}} (encoding `{profile.encoding}`, threshold "
        f"{profile.threshold}, see docs/construction.md). A verb whose head word is in L scores "
        "1. Fragment steps:\n"
    )
    md.append(_grounding_table(complete, depth=0))
    md.append("## 3. Expansion of the non-primitive steps -> complete tree\n")
    md.append(
        f"Strategy `recursive`, depth limit {args.depth}: target \"<step> in 1 phase\" with the "
        f"same source part of the prompt. {s['expanded']} steps expanded, {s['final_leaves']} "
        f"final Action leaves of which {s['primitive_leaves']} primitive "
        f"({s['primitive_rate']:.0%}); {s['conditions']} Fallback + Condition pairs; final leaves "
        f"per depth {s['depth_counts']}. Every step and sub-step:\n"
    )
    md.append(_grounding_table(complete, depth=None))
    md.append("The complete tree:\n")
    md.append(_fence(ascii_tree(complete.tree, unicode=True)))
    md.append(picture)
    ps = paper.summary()
    md.append("## 4. The paper's GPT-3 fragment, completed by the local model\n")
    md.append(
        "The local model's own fragment above may need no expansion (it depends on which verbs "
        "it chose). To show the construction step on the paper's example itself, the same "
        "`construct` call (strategy `recursive`, same source, same decoder) is applied to "
        f"text-davinci-003's fragment from the paper's Table 3: {ps['expanded']} steps expanded, "
        f"{ps['final_leaves']} final Action leaves of which {ps['primitive_leaves']} primitive "
        f"({ps['primitive_rate']:.0%}); {ps['conditions']} Fallback + Condition pairs; final "
        f"leaves per depth {ps['depth_counts']}.\n"
    )
    md.append(_grounding_table(paper, depth=None))
    md.append(_fence(ascii_tree(paper.tree, unicode=True)))
    md.append(picture_paper)
    md.append("## 5. Verb-restricted expansion: Install CPU in desktop\n")
    md.append(
        "Target (paper Table 4): `" + CPU_TASK + "`. Beyond the paper, the grammar admits only "
        "these verbs as the first word of a step, so every step is primitive by construction "
        "(the paper reports ChatGPT ignoring the restriction).\n"
    )
    md.append(_fence(cpu_call.prompt.rsplit("\n\n", 1)[-1] + cpu_call.output))
    md.append(
        f"{len(cpu_steps)} steps; starting with a verb of L: "
        f"{sum(ground_step(r.step).head in DEFAULT_VERBS for r in cpu_steps)}/{len(cpu_steps)}; "
        f"primitive by the similarity test: {sum(r.primitive for r in cpu_steps)}/{len(cpu_steps)}.\n"
    )
    md.append(_grounding_table(cpu, depth=1))
    md.append("## 6. Every LLM call\n")
    md.append("| # | purpose | prompt tokens | completion tokens | seconds | finish |\n|---|---|---|---|---|---|")
    for i, c in enumerate(decoder.calls, 1):
        md.append(f"| {i} | {c.purpose} | {c.prompt_tokens} | {c.completion_tokens} | "
                  f"{c.seconds:.1f} | {c.finish_reason} |")
    md.append("\nExpansion answers (prompt ends with the target line):\n")
    for c in decoder.calls[n_frag_calls:]:
        target = c.prompt.rsplit("Target Task: ", 1)[-1]
        md.append(_fence("Target Task: " + target + c.output))
    md.append(PICTURES[0][1] + "The complete tree as localbt.tree/1 JSON\n")
    md.append(_fence(dumps(complete.tree)))
    md.append(PICTURES[1][1] + "The paper's fragment, completed, as localbt.tree/1 JSON\n")
    md.append(_fence(dumps(paper.tree)))
    atomic_write_text(out, "\n".join(md) + "\n")
    print(f"wrote {out} ({len(decoder.calls)} calls, {time.perf_counter() - t_all:.0f} s)")
    print(f"complete tree: {s}")
    print(f"verb-restricted: {[r.step for r in cpu_steps]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
