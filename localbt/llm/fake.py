"""A scripted decoder for tests: answers come from a queue or a function, never from a model.

It honours the contract of ``Decoder`` (records every call, reports token counts) so that code
under test cannot tell it from a real one, except that it does not enforce the grammar: a test
that wants to see what happens with a bad answer simply enqueues one.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence

from localbt.errors import DecodeError
from localbt.llm.base import (
    FINISH_LENGTH,
    FINISH_STOP,
    CallRecord,
    Completion,
    Decoder,
    Request,
    Sampling,
)


def _count_tokens(text: str) -> int:
    """A stand-in token count: whitespace-separated pieces (deterministic, good enough)."""
    return len(text.split())


class FakeDecoder(Decoder):
    """``FakeDecoder(["Phase 1.\\nStep 1. Pick it.\\n"])`` or ``FakeDecoder(lambda p: ...)``."""

    prompt_style = "completion"

    def __init__(
        self,
        responses: Sequence[str] | Callable[[str], str] = (),
        *,
        model_id: str = "fake",
        prompt_style: str = "completion",
        adapter: bool = False,
    ) -> None:
        """``adapter``: behave as a model with a LoRA adapter, on at first, that ``set_adapter``
        switches (each call's record says which; the answers do not change)."""
        self.model_id = model_id
        self.prompt_style = prompt_style
        self._adapter_on: bool | None = True if adapter else None
        self.calls: list[CallRecord] = []
        self._fn: Callable[[str], str] | None = None
        self._queue: deque[str] = deque()
        if callable(responses):
            self._fn = responses
        else:
            self._queue.extend(responses)

    def adapter_active(self) -> bool | None:
        return self._adapter_on

    def set_adapter(self, active: bool) -> None:
        if self._adapter_on is not None:
            self._adapter_on = active

    def enqueue(self, text: str) -> None:
        """Add one scripted answer; answers are used first in, first out."""
        self._queue.append(text)

    def _complete(self, request: Request) -> Completion:
        # ``guard`` is accepted and not applied: a script has no second-best continuation.
        if self._queue:
            text = self._queue.popleft()
        elif self._fn is not None:
            text = self._fn(request.prompt)
        else:
            raise DecodeError(
                f"fake decoder has no scripted answer left for a {request.purpose!r} call"
            )
        for s in request.stop:
            if s and s in text:
                text = text[: text.index(s)]
        finish = FINISH_STOP
        pieces = text.split()
        if len(pieces) > request.max_tokens:
            # Mimic a budget cut: keep the first max_tokens pieces verbatim.
            end = 0
            for piece in pieces[: request.max_tokens]:
                end = text.index(piece, end) + len(piece)
            text, finish = text[:end], FINISH_LENGTH
        n_in, n_out = _count_tokens(request.prompt), _count_tokens(text)
        completion = Completion(text, n_in, n_out, seconds=0.0, finish_reason=finish)
        sampling = request.sampling or Sampling()
        return self._record(request, completion, request.prompt, request.max_tokens, sampling)
