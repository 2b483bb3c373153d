"""Speed and output bytes of one llama-cpp-python build (run it with each build's python).

    .venv/bin/python scripts/compare_isa.py MODEL.gguf
    /tmp/venv512/bin/python scripts/compare_isa.py MODEL.gguf   # LOCALBT_LLAMA_ISA=avx512 build

Prints one JSON line: the build's ISA, constrained and unconstrained tokens/s of the fast path,
and hashes of the output text and of the prompt's last logits, so two builds can be compared
for speed and for bit-identical results. ``T`` sets the thread count (default 2).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(path: str, free_tokens: int = 64) -> None:
    import llama_cpp
    import numpy as np
    from llama_cpp import Llama

    from localbt.grammar import GrammarSpec, build_gbnf, max_tokens
    from localbt.kb.store import load_kb
    from localbt.llm.fastdecode import greedy_decode
    from localbt.prompts import phase_step_prompt

    threads = int(os.environ.get("T", "2"))
    llama = Llama(model_path=path, n_ctx=2048, n_threads=threads, n_threads_batch=threads, seed=0, verbose=False)
    prompt = phase_step_prompt(load_kb().get("wheel-assembly"), "Desktop assembly")
    tokens = list(llama.tokenize(prompt.encode("utf-8"), add_bos=True))
    spec = GrammarSpec(phases=(3, 4), steps=(2, 4))
    penalties = dict(frequency_penalty=0.2, presence_penalty=0.0, repeat_penalty=1.0)
    llama.reset()
    llama.eval(tokens)
    logits = np.ctypeslib.as_array(
        llama_cpp.llama_get_logits_ith(llama._ctx.ctx, -1), shape=(llama._n_vocab,)
    ).copy()
    llama.reset()
    t0 = time.perf_counter()
    out, text, _ = greedy_decode(llama, tokens, build_gbnf(spec), max_tokens(spec), [], **penalties)
    constrained = time.perf_counter() - t0
    llama.reset()
    t0 = time.perf_counter()
    out2, text2, _ = greedy_decode(llama, tokens, None, free_tokens, [], **penalties)
    free = time.perf_counter() - t0
    flags_file = Path(sys.prefix) / ".llama-flags"
    flags = flags_file.read_text() if flags_file.is_file() else ""
    print(json.dumps({
        "isa": "avx512" if "GGML_AVX512=ON" in flags else "avx2",
        "model": Path(path).name,
        "threads": threads,
        "grammar_tok_s": round(len(out) / constrained, 2),
        "free_tok_s": round(len(out2) / free, 2),
        "tokens": [len(out), len(out2)],
        "text_sha": hashlib.sha256((text + "\0" + text2).encode()).hexdigest()[:16],
        "logits_sha": hashlib.sha256(logits.tobytes()).hexdigest()[:16],
    }))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: compare_isa.py MODEL.gguf [FREE_TOKENS]")
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 64)
