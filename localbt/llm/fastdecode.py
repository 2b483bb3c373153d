"""Greedy decoding with llama.cpp's low-level API: grammar-constrained at unconstrained speed.

Why this exists: ``Llama.create_completion(grammar=...)`` runs the grammar over the whole
vocabulary at every step (262k tokens for Gemma 3), which halves the tokens/s of a small model.
At temperature 0 only the argmax matters, so we take the argmax first, ask the grammar about that
one token, and mask the whole vocabulary only when it is rejected (what llama.cpp's own common
sampler does). The chosen token is the same one the full chain would choose, so the output is
byte-identical to ``create_completion(temperature=0, ...)`` with the same penalties.

Everything that decides a token or the returned text mirrors llama-cpp-python 0.3.36 exactly:
the penalty arithmetic is done by llama.cpp's own penalties sampler (on the few tokens it can
touch), the prompt-prefix reuse follows ``Llama.generate``, and the stop / multi-byte / length
rules follow ``Llama._create_completion``. ``tests/test_fastdecode.py`` holds it to that.
"""

from __future__ import annotations

import ctypes
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from localbt.errors import DecodeError, UsageError
from localbt.llm.base import LineGuard

__all__ = ["greedy_decode", "tokenize_prompt", "grammar_sampler"]


@dataclass
class _Snapshot:
    """The decoder state at a checkpoint, enough to decode again from there."""

    n_past: int  # tokens in the KV cache (the last accepted token is still pending)
    pending: list[int]
    completion: list[int]
    raw: bytes
    grammar: Any  # a clone of the grammar sampler
    penalties: Any  # a clone of the penalties sampler
    window: deque[int]
    counts: dict[int, int]
    banned: list[int] = field(default_factory=list)  # first tokens refused from here
    first: int | None = None  # the token chosen first after the snapshot, this time


# llama-cpp-python's structured layout of ``llama_token_data`` (id int32, logit f32, p f32).
_TOKEN_DATA_FIELDS = [("id", "<i4"), ("logit", "<f4"), ("p", "<f4")]


def tokenize_prompt(llama: Any, prompt: str) -> list[int]:
    """The prompt tokens ``create_completion(prompt)`` would evaluate (BOS rule included).

    Why: the fast path takes tokens, and they must be the very tokens of the straightforward path
    for the output to match; this is the same rule for a str prompt without ``suffix``.
    """
    if not prompt:
        raise UsageError("empty prompt: nothing to continue")
    model = llama._model
    bos = llama.token_bos()
    cls_id = model.token_cls()
    sep_id = model.token_sep()
    bos_tokens = [cls_id if cls_id != -1 else bos]
    if not model.add_bos_token() or bos_tokens[:1] == [-1]:
        bos_tokens = []
    eos_tokens = [sep_id if sep_id != -1 else llama.token_eos()]
    if not model.add_eos_token() and sep_id == -1:
        eos_tokens = []
    body = llama.tokenize(prompt.encode("utf-8"), add_bos=False, special=True)
    return bos_tokens + list(body) + eos_tokens


# Parsed grammars of one ``Llama``: a pristine sampler per grammar text, cloned for every call,
# so a batch of calls with the same grammar parses the GBNF once. Kept on the Llama object itself
# (a sampler points at that model's vocabulary) and freed with it.
_CACHE_ATTR = "_localbt_grammars"


def grammar_sampler(llama: Any, grammar: str) -> Any:
    """A fresh llama.cpp grammar sampler for ``grammar`` (GBNF, root rule ``root``).

    Raises ``DecodeError`` naming the problem when llama.cpp cannot parse the grammar.
    """
    import weakref

    import llama_cpp

    cache: dict[str, Any] | None = llama.__dict__.get(_CACHE_ATTR)
    if cache is None:
        cache = {}
        setattr(llama, _CACHE_ATTR, cache)
        weakref.finalize(llama, _free_all, cache)
    pristine = cache.get(grammar)
    if pristine is None:
        pristine = llama_cpp.llama_sampler_init_grammar(
            llama._model.vocab, grammar.encode("utf-8"), b"root"
        )
        if not pristine:
            first = grammar.strip().splitlines()[0] if grammar.strip() else "<empty>"
            raise DecodeError(f"llama.cpp rejected the GBNF grammar starting {first[:60]!r}")
        cache[grammar] = pristine
    return llama_cpp.llama_sampler_clone(pristine)


def _free_all(cache: dict[str, Any]) -> None:
    import llama_cpp

    for sampler in cache.values():
        llama_cpp.llama_sampler_free(sampler)
    cache.clear()


def _reuse_prefix(llama: Any, tokens: list[int]) -> list[int]:
    """Keep the evaluated prefix shared with ``tokens``; return the tokens still to evaluate.

    Mirrors ``Llama.generate`` (0.3.36) so that the KV state, and so every logit, is exactly
    the one ``create_completion`` would see after the same sequence of calls.
    """
    if llama.n_tokens > 0:
        longest = 0
        for a, b in zip(llama._input_ids.tolist(), tokens):
            if a != b:
                break
            longest += 1
        consumed = longest == len(tokens)
        if consumed and llama.n_tokens == len(tokens) and not llama._requires_eval:
            return []  # the logits of the last prompt token are still current
        reuse = longest - 1 if consumed else longest
        if reuse > 0 and llama._ctx.kv_cache_seq_rm(-1, reuse, -1):
            llama.n_tokens = reuse
            llama._requires_eval = True
            return tokens[reuse:]
    llama.reset()
    return tokens


def greedy_decode(
    llama: Any,
    prompt_tokens: list[int],
    grammar: str | None,
    max_tokens: int,
    stop: Sequence[str],
    *,
    frequency_penalty: float,
    presence_penalty: float,
    repeat_penalty: float,
    stats: dict[str, int] | None = None,
    guard: LineGuard | None = None,
) -> tuple[list[int], str, str]:
    """Greedy (temperature 0) completion of ``prompt_tokens`` on a ready ``llama_cpp.Llama``.

    Returns ``(completion_tokens, text, finish_reason)`` equal to what
    ``create_completion(prompt, temperature=0, max_tokens=..., stop=..., grammar=
    LlamaGrammar.from_string(grammar), <same penalties>)`` returns for the same model state:
    the tokens it counted, ``choices[0].text`` and ``choices[0].finish_reason`` ("stop" or
    "length"). ``grammar`` is GBNF text with a ``root`` rule, or None for free text.
    ``stats``, when given, receives counts: ``prompt_evaluated`` (prompt tokens actually
    evaluated; fewer than the prompt when a cached prefix was reused), ``sampled`` and
    ``rejected`` (steps where the grammar refused the argmax and the full vocabulary was masked)
    and ``refused`` (lines the ``guard`` sent back).

    ``guard`` (optional) checks the answer line by line: at each point where
    ``guard.checkpoint(text)`` is true the decoder keeps a snapshot (KV length, grammar and
    penalty state); when ``guard.refuse(text)`` refuses a finished line, it returns to the last
    snapshot, forbids there the token it chose first last time, and decodes on. At most
    ``guard.retries`` refusals per snapshot: then the line stays.
    """
    import llama_cpp
    import numpy as np

    if not prompt_tokens:
        raise UsageError("empty prompt: nothing to continue")
    n_ctx = llama._n_ctx
    if len(prompt_tokens) >= n_ctx:
        raise UsageError(
            f"prompt of {len(prompt_tokens)} tokens does not fit the context window of {n_ctx}"
        )
    if max_tokens is None or max_tokens <= 0:
        max_tokens = n_ctx - len(prompt_tokens)
    if max_tokens + len(prompt_tokens) >= n_ctx:
        max_tokens = n_ctx - len(prompt_tokens)

    vocab = llama._model.vocab
    n_vocab = llama._n_vocab
    ctx = llama._ctx.ctx
    bos = llama.token_bos()
    stop_bytes = [s.encode("utf-8") for s in stop]
    last_n = llama.last_n_tokens_size

    # The penalties sampler of create_completion's chain, fed the same accepted tokens. It is
    # applied only to the tokens in its window: it changes no other logit.
    penalties = llama_cpp.llama_sampler_init_penalties(
        n_vocab, last_n, repeat_penalty, frequency_penalty, presence_penalty
    )
    use_penalties = last_n != 0 and not (
        repeat_penalty == 1.0 and frequency_penalty == 0.0 and presence_penalty == 0.0
    )
    window: deque[int] = deque()
    counts: dict[int, int] = {}
    gsmpl = grammar_sampler(llama, grammar) if grammar is not None else None

    one = np.zeros(1, dtype=_TOKEN_DATA_FIELDS)
    one_arr = llama_cpp.llama_token_data_array(
        data=one.ctypes.data_as(llama_cpp.llama_token_data_p), size=1, selected=-1, sorted=False
    )
    full: Any = None  # allocated on first grammar rejection
    full_arr: Any = None
    pieces: dict[int, bytes] = {}

    completion: list[int] = []
    raw = b""
    finish_reason = "length"
    text = b""
    multibyte_fix = 0
    try:
        pending = _reuse_prefix(llama, list(prompt_tokens))
        if stats is not None:
            stats["prompt_evaluated"] = len(pending)
            stats.setdefault("sampled", 0)
            stats.setdefault("rejected", 0)
            stats.setdefault("refused", 0)
        snap: _Snapshot | None = None
        while True:
            if pending:
                llama.eval(pending)
            logits = np.ctypeslib.as_array(
                llama_cpp.llama_get_logits_ith(ctx, -1), shape=(n_vocab,)
            )
            if use_penalties and counts:
                ids = np.fromiter(counts.keys(), dtype=np.int32, count=len(counts))
                small = np.zeros(len(ids), dtype=_TOKEN_DATA_FIELDS)
                small["id"] = ids
                small["logit"] = logits[ids]
                small_arr = llama_cpp.llama_token_data_array(
                    data=small.ctypes.data_as(llama_cpp.llama_token_data_p),
                    size=len(ids),
                    selected=-1,
                    sorted=False,
                )
                llama_cpp.llama_sampler_apply(penalties, ctypes.byref(small_arr))
                scores = logits.copy()
                scores[ids] = small["logit"]
            else:
                scores = logits
            # Right after a snapshot the guard's refused first tokens are out of the running.
            first_after_snap = snap is not None and snap.first is None
            candidates = scores
            if first_after_snap and snap.banned:  # type: ignore[union-attr]
                candidates = scores.copy()
                candidates[snap.banned] = -np.inf  # type: ignore[union-attr]
            token = int(np.argmax(candidates))
            if gsmpl is not None:
                one["id"][0] = token
                one["logit"][0] = candidates[token]
                one_arr.size = 1
                one_arr.selected = -1
                llama_cpp.llama_sampler_apply(gsmpl, ctypes.byref(one_arr))
                if one["logit"][0] == -np.inf:
                    if stats is not None:
                        stats["rejected"] += 1
                    # Rejected: mask the whole vocabulary, exactly as the chain would.
                    if full is None:
                        full = np.zeros(n_vocab, dtype=_TOKEN_DATA_FIELDS)
                        full_arr = llama_cpp.llama_token_data_array(
                            data=full.ctypes.data_as(llama_cpp.llama_token_data_p),
                            size=n_vocab,
                            selected=-1,
                            sorted=False,
                        )
                    token = _masked_argmax(gsmpl, full, full_arr, candidates, n_vocab)
                    if token < 0 and candidates is not scores:
                        # The grammar allows nothing but refused starts: keep a refused one.
                        token = _masked_argmax(gsmpl, full, full_arr, scores, n_vocab)
                    if token < 0:
                        raise DecodeError(
                            "the grammar allows no token after "
                            f"{raw.decode('utf-8', errors='replace')[-60:]!r}"
                        )
                llama_cpp.llama_sampler_accept(gsmpl, token)
            if first_after_snap:
                snap.first = token  # type: ignore[union-attr]
            llama_cpp.llama_sampler_accept(penalties, token)
            if stats is not None:
                stats["sampled"] += 1
            if last_n != 0:
                counts[token] = counts.get(token, 0) + 1
                if len(window) >= last_n:
                    old = window.popleft()
                    counts[old] -= 1
                    if counts[old] == 0:
                        del counts[old]
                window.append(token)

            # From here on: Llama._create_completion's bookkeeping, rule for rule.
            if llama_cpp.llama_vocab_is_eog(vocab, token):
                text = _strip_bos(completion, raw, bos)
                finish_reason = "stop"
                break
            completion.append(token)
            piece = pieces.get(token)
            if piece is None:
                piece = llama._model.detokenize([token], special=False)
                if token == bos:  # detokenize drops a leading space after BOS; keep it raw
                    piece = _raw_piece(llama, token)
                pieces[token] = piece
            raw += piece
            all_text = _strip_bos(completion, raw, bos)
            for k, char in enumerate(all_text[-3:]):
                k = 3 - k
                for num, pattern in ((2, 192), (3, 224), (4, 240)):
                    if num > k and pattern & char == pattern:
                        multibyte_fix = num - k
            if multibyte_fix > 0:
                multibyte_fix -= 1
                pending = [token]
                continue
            hits = [s for s in stop_bytes if s in all_text]
            if hits:
                text = all_text[: all_text.index(hits[0])]
                finish_reason = "stop"
                break
            if len(completion) >= max_tokens:
                text = all_text
                finish_reason = "length"
                break
            pending = [token]
            if guard is not None:
                decoded = all_text.decode("utf-8", errors="ignore")
                if (
                    b"\n" in piece
                    and snap is not None
                    and len(snap.banned) < guard.retries
                    and snap.first is not None
                    and guard.refuse(decoded[: decoded.rindex("\n") + 1])
                ):
                    if stats is not None:
                        stats["refused"] += 1
                    snap.banned.append(snap.first)
                    snap.first = None
                    llama._ctx.kv_cache_seq_rm(-1, snap.n_past, -1)
                    llama.n_tokens = snap.n_past
                    pending, completion, raw = list(snap.pending), list(snap.completion), snap.raw
                    window, counts, multibyte_fix = deque(snap.window), dict(snap.counts), 0
                    llama_cpp.llama_sampler_free(penalties)
                    penalties = llama_cpp.llama_sampler_clone(snap.penalties)
                    if gsmpl is not None:
                        llama_cpp.llama_sampler_free(gsmpl)
                        gsmpl = llama_cpp.llama_sampler_clone(snap.grammar)
                    continue
                if guard.checkpoint(decoded):
                    _free_snapshot(snap)
                    snap = _Snapshot(
                        n_past=llama.n_tokens,
                        pending=list(pending),
                        completion=list(completion),
                        raw=raw,
                        grammar=None if gsmpl is None else llama_cpp.llama_sampler_clone(gsmpl),
                        penalties=llama_cpp.llama_sampler_clone(penalties),
                        window=deque(window),
                        counts=dict(counts),
                    )
    finally:
        llama_cpp.llama_sampler_free(penalties)
        if gsmpl is not None:
            llama_cpp.llama_sampler_free(gsmpl)
        _free_snapshot(snap)
    return completion, text.decode("utf-8", errors="ignore"), finish_reason


def _masked_argmax(gsmpl: Any, full: Any, full_arr: Any, scores: Any, n_vocab: int) -> int:
    """The best token the grammar allows under ``scores``, or -1 when it allows none."""
    import llama_cpp
    import numpy as np

    full["id"] = np.arange(n_vocab, dtype=np.int32)
    full["logit"] = scores
    full["p"] = 0.0
    full_arr.size = n_vocab
    full_arr.selected = -1
    llama_cpp.llama_sampler_apply(gsmpl, ctypes.byref(full_arr))
    masked = full["logit"]
    token = int(np.argmax(masked))
    return -1 if masked[token] == -np.inf else token


def _free_snapshot(snap: _Snapshot | None) -> None:
    import llama_cpp

    if snap is None:
        return
    if snap.grammar is not None:
        llama_cpp.llama_sampler_free(snap.grammar)
    llama_cpp.llama_sampler_free(snap.penalties)
    snap.grammar = snap.penalties = None


def _raw_piece(llama: Any, token: int) -> bytes:
    """A token's piece without detokenize's leading-space rule for BOS."""
    import llama_cpp

    buf = (ctypes.c_char * 256)()
    n = llama_cpp.llama_token_to_piece(llama._model.vocab, token, buf, 256, 0, False)
    return bytes(buf[: max(n, 0)])


def _strip_bos(completion: list[int], raw: bytes, bos: int) -> bytes:
    """``LlamaModel.detokenize``'s rule: drop one leading space when the first token is BOS."""
    if completion and completion[0] == bos and raw[:1] == b" ":
        return raw[1:]
    return raw
