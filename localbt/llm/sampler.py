"""Choosing the next token greedily, as llama.cpp's sampler chain would at temperature 0.

Why: ``create_completion(grammar=...)`` runs the penalties and then the grammar over the whole
vocabulary at every step (262k tokens for Gemma 3), and at temperature 0 only the argmax of the
result matters. ``GreedySampler`` gets the same argmax cheaply: llama.cpp's own penalties sampler
adjusts only the tokens in its window (it changes no other logit), the grammar is asked about the
argmax alone, and when it rejects it, about the next-best tokens one at a time; the whole
vocabulary is masked only when none of those is allowed. The chosen token is the one the full
chain would choose.

``SamplerState`` copies everything ``accept`` changes (the grammar's parse position, the
penalties' window), so that ``localbt.llm.rollback`` can decode a line again from its start.
"""

from __future__ import annotations

import ctypes
import weakref
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from localbt.errors import DecodeError
from localbt.llm.llama_internals import LlamaInternals

if TYPE_CHECKING:
    import numpy as np

__all__ = ["GreedySampler", "SamplerState", "grammar_sampler", "parse_grammar"]

# llama-cpp-python's structured layout of ``llama_token_data`` (id int32, logit f32, p f32).
_TOKEN_DATA_FIELDS = [("id", "<i4"), ("logit", "<f4"), ("p", "<f4")]

#: After the grammar rejects the argmax, how many next-best tokens are asked about one at a time
#: before the whole vocabulary is masked.
NEXT_TRIES = 32

# Parsed grammars of one ``Llama``: a pristine sampler per grammar text, cloned for every call,
# so a batch of calls with the same grammar parses the GBNF once. Kept on the Llama object itself
# (a sampler points at that model's vocabulary) and freed with it.
_CACHE_ATTR = "_localbt_grammars"


def parse_grammar(vocab: Any, grammar: str) -> Any:
    """A new llama.cpp grammar sampler for GBNF ``grammar`` (root rule ``root``) over ``vocab``.

    Raises ``DecodeError`` naming the grammar's first line when llama.cpp cannot parse it.
    """
    import llama_cpp

    sampler = llama_cpp.llama_sampler_init_grammar(vocab, grammar.encode("utf-8"), b"root")
    if not sampler:
        first = grammar.strip().splitlines()[0] if grammar.strip() else "<empty>"
        raise DecodeError(f"llama.cpp rejected the GBNF grammar starting {first[:60]!r}")
    return sampler


def grammar_sampler(internals: LlamaInternals, grammar: str) -> Any:
    """A fresh grammar sampler for ``grammar``: a clone of the one parsed for this ``Llama``."""
    import llama_cpp

    llama = internals.llama
    cache: dict[str, Any] | None = llama.__dict__.get(_CACHE_ATTR)
    if cache is None:
        cache = {}
        setattr(llama, _CACHE_ATTR, cache)
        weakref.finalize(llama, _free_all, cache)
    pristine = cache.get(grammar)
    if pristine is None:
        pristine = parse_grammar(internals.vocab, grammar)
        cache[grammar] = pristine
    return llama_cpp.llama_sampler_clone(pristine)


def _free_all(cache: dict[str, Any]) -> None:
    import llama_cpp

    for sampler in cache.values():
        llama_cpp.llama_sampler_free(sampler)
    cache.clear()


def _token_data_array(data: Any) -> Any:
    """A ``llama_token_data_array`` over the structured numpy array ``data`` (shared memory)."""
    import llama_cpp

    return llama_cpp.llama_token_data_array(
        data=data.ctypes.data_as(llama_cpp.llama_token_data_p),
        size=len(data),
        selected=-1,
        sorted=False,
    )


@dataclass
class SamplerState:
    """A copy of a ``GreedySampler``'s state; it owns its two llama.cpp sampler clones."""

    grammar: Any  # a clone of the grammar sampler, or None for free text
    penalties: Any  # a clone of the penalties sampler
    window: deque[int]
    counts: dict[int, int]

    def free(self) -> None:
        """Free the clones (once; later calls do nothing)."""
        import llama_cpp

        if self.grammar is not None:
            llama_cpp.llama_sampler_free(self.grammar)
        if self.penalties is not None:
            llama_cpp.llama_sampler_free(self.penalties)
        self.grammar = self.penalties = None


class GreedySampler:
    """The greedy choice of ``create_completion``'s chain: penalties, grammar, argmax.

    ``grammar`` is GBNF text with a ``root`` rule, or None for free text (``DecodeError`` when
    llama.cpp cannot parse it). Call ``choose`` then ``accept`` once per token; ``close`` frees
    the llama.cpp samplers.
    """

    def __init__(
        self,
        internals: LlamaInternals,
        grammar: str | None,
        *,
        frequency_penalty: float,
        presence_penalty: float,
        repeat_penalty: float,
    ) -> None:
        import llama_cpp
        import numpy as np

        self._n_vocab = internals.n_vocab
        self._last_n = internals.llama.last_n_tokens_size
        self._penalties = llama_cpp.llama_sampler_init_penalties(
            self._n_vocab, self._last_n, repeat_penalty, frequency_penalty, presence_penalty
        )
        self._use_penalties = self._last_n != 0 and not (
            repeat_penalty == 1.0 and frequency_penalty == 0.0 and presence_penalty == 0.0
        )
        # The tokens in the penalties' window and how often each occurs: the only tokens whose
        # logits the penalties sampler can change.
        self._window: deque[int] = deque()
        self._counts: dict[int, int] = {}
        try:
            self._grammar = grammar_sampler(internals, grammar) if grammar is not None else None
        except DecodeError:
            llama_cpp.llama_sampler_free(self._penalties)
            raise
        self._one = np.zeros(1, dtype=_TOKEN_DATA_FIELDS)
        self._one_arr = _token_data_array(self._one)
        self._full: Any = None  # the whole vocabulary, allocated on the first grammar rejection
        self._full_arr: Any = None

    def choose(self, logits: np.ndarray, banned: Sequence[int] = ()) -> tuple[int, bool]:
        """The token greedy decoding takes after ``logits``, and whether the grammar rejected the
        plain argmax (then the next-best tokens were asked about, or the whole vocabulary masked).

        ``banned`` tokens are out of the running unless the grammar allows nothing else. The
        token is -1 when the grammar allows no token at all.
        """
        import numpy as np

        scores = self._penalized(logits)
        candidates = scores
        if banned:
            candidates = scores.copy()
            candidates[list(banned)] = -np.inf
        token = int(np.argmax(candidates))
        if self._grammar is None or self._grammar_allows(token, candidates[token]):
            return token, False
        token = self._next_allowed(candidates, token)
        if token < 0:
            token = self._masked_argmax(candidates)
        if token < 0 and candidates is not scores:
            token = self._masked_argmax(scores)  # only banned starts are allowed: keep one
        return token, True

    def accept(self, token: int) -> None:
        """Advance the grammar and the penalties' window past ``token``."""
        import llama_cpp

        if self._grammar is not None:
            llama_cpp.llama_sampler_accept(self._grammar, token)
        llama_cpp.llama_sampler_accept(self._penalties, token)
        if self._last_n != 0:
            self._counts[token] = self._counts.get(token, 0) + 1
            if len(self._window) >= self._last_n:
                old = self._window.popleft()
                self._counts[old] -= 1
                if self._counts[old] == 0:
                    del self._counts[old]
            self._window.append(token)

    def save(self) -> SamplerState:
        """A copy of the current state (the caller frees it with ``SamplerState.free``)."""
        import llama_cpp

        return SamplerState(
            grammar=None if self._grammar is None else llama_cpp.llama_sampler_clone(self._grammar),
            penalties=llama_cpp.llama_sampler_clone(self._penalties),
            window=deque(self._window),
            counts=dict(self._counts),
        )

    def restore(self, state: SamplerState) -> None:
        """Return to ``state`` (which stays valid: it can be restored again)."""
        import llama_cpp

        self._window, self._counts = deque(state.window), dict(state.counts)
        llama_cpp.llama_sampler_free(self._penalties)
        self._penalties = llama_cpp.llama_sampler_clone(state.penalties)
        if self._grammar is not None:
            llama_cpp.llama_sampler_free(self._grammar)
            self._grammar = llama_cpp.llama_sampler_clone(state.grammar)

    def close(self) -> None:
        """Free the llama.cpp samplers."""
        SamplerState(self._grammar, self._penalties, self._window, self._counts).free()
        self._grammar = self._penalties = None

    def _penalized(self, logits: np.ndarray) -> np.ndarray:
        """``logits`` after the penalties (the same array when they cannot change anything)."""
        import llama_cpp
        import numpy as np

        if not (self._use_penalties and self._counts):
            return logits
        ids = np.fromiter(self._counts.keys(), dtype=np.int32, count=len(self._counts))
        small = np.zeros(len(ids), dtype=_TOKEN_DATA_FIELDS)
        small["id"] = ids
        small["logit"] = logits[ids]
        small_arr = _token_data_array(small)
        llama_cpp.llama_sampler_apply(self._penalties, ctypes.byref(small_arr))
        scores = logits.copy()
        scores[ids] = small["logit"]
        return scores

    def _grammar_allows(self, token: int, logit: float) -> bool:
        import llama_cpp
        import numpy as np

        self._one["id"][0] = token
        self._one["logit"][0] = logit
        self._one_arr.size = 1
        self._one_arr.selected = -1
        llama_cpp.llama_sampler_apply(self._grammar, ctypes.byref(self._one_arr))
        return bool(self._one["logit"][0] != -np.inf)

    def _next_allowed(self, scores: np.ndarray, rejected: int) -> int:
        """The best token the grammar allows under ``scores``, asked one token at a time among
        the ``NEXT_TRIES`` next-best tokens after ``rejected``; -1 when none of them is allowed.

        Why: a full-vocabulary grammar pass costs more than a forward pass on Gemma 3's 262k
        tokens (``scripts/bench_refusal.py``), and after a rejection the grammar usually allows
        one of the next few tokens. Tokens are visited in the order of ``np.argmax`` over the
        masked vocabulary (higher score first, lower id first among equal scores), so the token
        is the one ``_masked_argmax`` would return.
        """
        import numpy as np

        work = scores.copy()
        work[rejected] = -np.inf
        for _ in range(NEXT_TRIES):
            token = int(np.argmax(work))
            if work[token] == -np.inf:
                return -1
            if self._grammar_allows(token, work[token]):
                return token
            work[token] = -np.inf
        return -1

    def _masked_argmax(self, scores: np.ndarray) -> int:
        """The best token the grammar allows under ``scores``, or -1 when it allows none."""
        import llama_cpp
        import numpy as np

        if self._full is None:
            self._full = np.zeros(self._n_vocab, dtype=_TOKEN_DATA_FIELDS)
            self._full_arr = _token_data_array(self._full)
        self._full["id"] = np.arange(self._n_vocab, dtype=np.int32)
        self._full["logit"] = scores
        self._full["p"] = 0.0
        self._full_arr.size = self._n_vocab
        self._full_arr.selected = -1
        llama_cpp.llama_sampler_apply(self._grammar, ctypes.byref(self._full_arr))
        masked = self._full["logit"]
        token = int(np.argmax(masked))
        return -1 if masked[token] == -np.inf else token
