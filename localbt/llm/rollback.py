"""Going back to where a line began, so that a refused line is decoded again differently.

The decode loop keeps at most one ``Checkpoint``: the state where the line now being decoded
began (KV cache length, the tokens still to evaluate, the completion so far, a copy of the
sampler). When a ``LineGuard`` refuses the finished line, ``Rollback.rewind`` restores all of it
and bans the token chosen first there last time, so the greedy answer goes on with the next-best
way to start that line. Everything stays deterministic: the same refusals, in the same places.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from localbt.llm.llama_internals import LlamaInternals
from localbt.llm.sampler import GreedySampler, SamplerState

__all__ = ["Checkpoint", "Rollback"]


@dataclass
class Checkpoint:
    """The decoder state at the start of a line, enough to decode the line again."""

    n_past: int  # tokens in the KV cache (the last accepted token is still pending)
    pending: list[int]
    completion: list[int]
    raw: bytes
    sampler: SamplerState
    banned: list[int] = field(default_factory=list)  # first tokens refused from here
    first: int | None = None  # the token chosen first after the checkpoint, this time


class Rollback:
    """The checkpoint of one decode call and the way back to it.

    Per token: ``first_token_bans`` before the choice, ``chose_first`` after it when the choice
    was the line's first token. Per finished line: ``can_retry`` then ``rewind``, or ``take`` a
    new checkpoint. ``close`` frees the checkpoint's sampler copies.
    """

    def __init__(self, internals: LlamaInternals, sampler: GreedySampler) -> None:
        self._internals = internals
        self._sampler = sampler
        self._checkpoint: Checkpoint | None = None

    def first_token_bans(self) -> list[int] | None:
        """The tokens refused as the line's first token when the next choice is that first
        token (right after the checkpoint), else None."""
        cp = self._checkpoint
        return cp.banned if cp is not None and cp.first is None else None

    def chose_first(self, token: int) -> None:
        """Record the line's first token (banned there if the line is refused)."""
        assert self._checkpoint is not None
        self._checkpoint.first = token

    def can_retry(self, retries: int) -> bool:
        """True when the line since the checkpoint may be refused: fewer than ``retries``
        refusals there so far."""
        cp = self._checkpoint
        return cp is not None and len(cp.banned) < retries and cp.first is not None

    def take(self, pending: list[int], completion: list[int], raw: bytes) -> None:
        """Replace the checkpoint with the current state (the KV length is read from llama)."""
        self.close()
        self._checkpoint = Checkpoint(
            n_past=self._internals.llama.n_tokens,
            pending=list(pending),
            completion=list(completion),
            raw=raw,
            sampler=self._sampler.save(),
        )

    def rewind(self) -> tuple[list[int], list[int], bytes]:
        """Back to the checkpoint, its first token banned; returns (pending, completion, raw)."""
        cp = self._checkpoint
        assert cp is not None and cp.first is not None
        cp.banned.append(cp.first)
        cp.first = None
        self._internals.drop_kv_from(cp.n_past)
        self._internals.llama.n_tokens = cp.n_past
        self._sampler.restore(cp.sampler)
        return list(cp.pending), list(cp.completion), cp.raw

    def close(self) -> None:
        """Free the checkpoint's sampler copies."""
        if self._checkpoint is not None:
            self._checkpoint.sampler.free()
