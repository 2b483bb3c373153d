"""Greedy decoding with llama.cpp's low-level API: grammar-constrained at unconstrained speed.

Why this exists: ``Llama.create_completion(grammar=...)`` runs the grammar over the whole
vocabulary at every step (262k tokens for Gemma 3), which halves the tokens/s of a small model.
At temperature 0 only the argmax matters: ``localbt.llm.sampler`` takes it first and asks the
grammar about that one token, so the output is byte-identical to
``create_completion(temperature=0, ...)`` with the same penalties.

Everything that decides a token or the returned text mirrors llama-cpp-python 0.3.36 exactly:
the sampler (``localbt.llm.sampler``), the prompt-prefix reuse (``Llama.generate``) and the
stop / multi-byte / length rules (``Llama._create_completion``, in ``_Answer`` here).
``tests/test_fastdecode.py`` holds it to that. With a ``LineGuard`` the loop can also go back to
the start of a refused line (``localbt.llm.rollback``). Private ``Llama`` attributes are read in
``localbt.llm.llama_internals`` only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from localbt.errors import DecodeError, UsageError
from localbt.llm.base import LineGuard
from localbt.llm.llama_internals import LlamaInternals
from localbt.llm.rollback import Rollback
from localbt.llm.sampler import GreedySampler

__all__ = ["greedy_decode", "tokenize_prompt"]


def tokenize_prompt(llama: Any, prompt: str) -> list[int]:
    """The prompt tokens ``create_completion(prompt)`` would evaluate (BOS rule included).

    Why: the fast path takes tokens, and they must be the very tokens of the straightforward path
    for the output to match; this is the same rule for a str prompt without ``suffix``.
    """
    if not prompt:
        raise UsageError("empty prompt: nothing to continue")
    internals = LlamaInternals(llama)
    bos = llama.token_bos()
    cls_id = internals.token_cls()
    sep_id = internals.token_sep()
    bos_tokens = [cls_id if cls_id != -1 else bos]
    if not internals.adds_bos() or bos_tokens[:1] == [-1]:
        bos_tokens = []
    eos_tokens = [sep_id if sep_id != -1 else llama.token_eos()]
    if not internals.adds_eos() and sep_id == -1:
        eos_tokens = []
    body = llama.tokenize(prompt.encode("utf-8"), add_bos=False, special=True)
    return bos_tokens + list(body) + eos_tokens


def _reuse_prefix(internals: LlamaInternals, tokens: list[int]) -> list[int]:
    """Keep the evaluated prefix shared with ``tokens``; return the tokens still to evaluate.

    Mirrors ``Llama.generate`` (0.3.36) so that the KV state, and so every logit, is exactly
    the one ``create_completion`` would see after the same sequence of calls. A prefix kept
    this way was evaluated in other batches than a fresh evaluation would use, and llama.cpp's
    CPU logits depend on the batches; ``localbt.llm.llama`` therefore leaves in the cache only
    a prompt's own first batch (its module doc).
    """
    llama = internals.llama
    if llama.n_tokens > 0:
        longest = 0
        for a, b in zip(internals.evaluated_tokens(), tokens):
            if a != b:
                break
            longest += 1
        consumed = longest == len(tokens)
        if consumed and llama.n_tokens == len(tokens) and internals.logits_current():
            return []  # the logits of the last prompt token are still current
        reuse = longest - 1 if consumed else longest
        if reuse > 0 and internals.drop_kv_from(reuse):
            llama.n_tokens = reuse
            internals.mark_logits_stale()
            return tokens[reuse:]
    llama.reset()
    return tokens


class _Answer:
    """The completion so far and ``Llama._create_completion``'s rules, rule for rule, for when it
    ends and what its text is: end-of-text token, unfinished UTF-8 character, stop string, length.
    """

    def __init__(self, internals: LlamaInternals, stop: Sequence[str], max_tokens: int) -> None:
        self._internals = internals
        self._bos = internals.llama.token_bos()
        self._stop = [s.encode("utf-8") for s in stop]
        self._max_tokens = max_tokens
        self._pieces: dict[int, bytes] = {}
        self.tokens: list[int] = []
        self.raw = b""
        self.piece = b""  # the bytes of the last token added
        self.text = b""  # the answer's text; final once ``add`` returned a finish reason
        self.mid_character = False  # the last token ended inside a multi-byte character
        self._multibyte_fix = 0

    def add(self, token: int) -> str | None:
        """Append ``token``; the finish reason ("stop" or "length") when the answer ends here."""
        if self._internals.is_end_of_generation(token):
            self.text = self._strip_bos()
            return "stop"
        self.tokens.append(token)
        self.piece = self._piece(token)
        self.raw += self.piece
        self.text = self._strip_bos()
        for k, char in enumerate(self.text[-3:]):
            k = 3 - k
            for num, pattern in ((2, 192), (3, 224), (4, 240)):
                if num > k and pattern & char == pattern:
                    self._multibyte_fix = num - k
        self.mid_character = self._multibyte_fix > 0
        if self.mid_character:
            self._multibyte_fix -= 1
            return None
        hits = [s for s in self._stop if s in self.text]
        if hits:
            self.text = self.text[: self.text.index(hits[0])]
            return "stop"
        if len(self.tokens) >= self._max_tokens:
            return "length"
        return None

    def restore(self, tokens: list[int], raw: bytes) -> None:
        """Back to an earlier state of the answer (a rollback)."""
        self.tokens, self.raw, self._multibyte_fix = tokens, raw, 0

    def _piece(self, token: int) -> bytes:
        piece = self._pieces.get(token)
        if piece is None:
            piece = self._internals.detokenize(token)
            if token == self._bos:  # detokenize drops a leading space after BOS; keep it raw
                piece = self._internals.raw_piece(token)
            self._pieces[token] = piece
        return piece

    def _strip_bos(self) -> bytes:
        """``LlamaModel.detokenize``'s rule: drop one leading space when the first token is BOS."""
        if self.tokens and self.tokens[0] == self._bos and self.raw[:1] == b" ":
            return self.raw[1:]
        return self.raw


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
    ``rejected`` (steps where the grammar refused the argmax and the next-best tokens were
    tried), ``refused`` (lines the ``guard`` sent back) and ``discarded`` (the tokens decoded for
    them).

    ``guard`` (optional) checks the answer line by line: at each point where
    ``guard.checkpoint(text)`` is true the decoder keeps a checkpoint (KV length, grammar and
    penalty state); when ``guard.refuse(text)`` refuses a finished line, or
    ``guard.refuse_early(text)`` the line being written, it returns to the last checkpoint,
    forbids there the token it chose first last time, and decodes on. At most ``guard.retries``
    refusals per checkpoint: then the line stays.
    """
    if not prompt_tokens:
        raise UsageError("empty prompt: nothing to continue")
    internals = LlamaInternals(llama)
    n_ctx = internals.n_ctx
    if len(prompt_tokens) >= n_ctx:
        raise UsageError(
            f"prompt of {len(prompt_tokens)} tokens does not fit the context window of {n_ctx}"
        )
    if max_tokens is None or max_tokens <= 0 or max_tokens + len(prompt_tokens) >= n_ctx:
        max_tokens = n_ctx - len(prompt_tokens)

    sampler = GreedySampler(
        internals,
        grammar,
        frequency_penalty=frequency_penalty,
        presence_penalty=presence_penalty,
        repeat_penalty=repeat_penalty,
    )
    rollback = Rollback(internals, sampler)
    answer = _Answer(internals, stop, max_tokens)
    counts = stats if stats is not None else {}
    try:
        pending = _reuse_prefix(internals, list(prompt_tokens))
        counts["prompt_evaluated"] = len(pending)
        for key in ("sampled", "rejected", "refused", "discarded"):
            counts.setdefault(key, 0)
        while True:
            if pending:
                llama.eval(pending)
            bans = rollback.first_token_bans()
            token, rejected = sampler.choose(internals.logits(), bans or ())
            counts["rejected"] += int(rejected)
            if token < 0:
                raise DecodeError(
                    "the grammar allows no token after "
                    f"{answer.raw.decode('utf-8', errors='replace')[-60:]!r}"
                )
            sampler.accept(token)
            if bans is not None:
                rollback.chose_first(token)
            counts["sampled"] += 1
            finish = answer.add(token)
            if finish is not None:
                return answer.tokens, answer.text.decode("utf-8", errors="ignore"), finish
            pending = [token]
            if guard is None or answer.mid_character:
                continue
            decoded = answer.text.decode("utf-8", errors="ignore")
            if rollback.can_retry(guard.retries) and (
                guard.refuse(decoded[: decoded.rindex("\n") + 1])
                if b"\n" in answer.piece
                else guard.refuse_early(decoded)
            ):
                counts["refused"] += 1
                kept_before = len(answer.tokens)
                pending, tokens, raw = rollback.rewind()
                counts["discarded"] += kept_before - len(tokens)
                answer.restore(tokens, raw)
            elif guard.checkpoint(decoded):
                rollback.take(pending, answer.tokens, answer.raw)
    finally:
        sampler.close()
        rollback.close()
