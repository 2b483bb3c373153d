"""The decoder contract: what every language-model backend gives the rest of localbt.

A decoder turns a prompt into text, optionally constrained by a GBNF grammar, and keeps a record
of every call (``decoder.calls``) so that a run can write ``calls.jsonl`` and ``--verbose`` can
show what the model saw and said. Backends: ``llama.LlamaDecoder`` (real GGUF models) and
``fake.FakeDecoder`` (scripted, for tests).
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

#: Why a completion ended: the grammar (or a stop string / end-of-text) closed it, or the token
#: budget ran out.
FINISH_STOP = "stop"
FINISH_LENGTH = "length"


@dataclass(frozen=True)
class Completion:
    """One model answer and what it cost."""

    text: str
    prompt_tokens: int
    completion_tokens: int
    seconds: float
    finish_reason: str = FINISH_STOP


@dataclass(frozen=True)
class Sampling:
    """Repetition control handed to llama.cpp; temperature is always 0 (greedy).

    ``frequency_penalty`` 0.2 is the paper's setting (section 4.1); ``repeat_penalty`` 1.0 and
    ``presence_penalty`` 0.0 mean "off" in llama.cpp.
    """

    frequency_penalty: float = 0.2
    presence_penalty: float = 0.0
    repeat_penalty: float = 1.0

    def to_json(self) -> dict[str, float]:
        return asdict(self)


@dataclass
class CallRecord:
    """Everything about one LLM call, as written to ``calls.jsonl``."""

    purpose: str
    prompt: str
    output: str
    prompt_tokens: int
    completion_tokens: int
    seconds: float
    grammar_sha256: str | None
    model: str
    finish_reason: str = FINISH_STOP
    max_tokens: int | None = None
    sampling: dict[str, float] = field(default_factory=dict)
    grammar: str | None = None
    #: Steps a ``LineGuard`` sent back during this call, each with the reason.
    refused: list[str] = field(default_factory=list)
    #: Tokens decoded for the refused steps and thrown away (the time a refusal costs).
    refused_tokens: int = 0
    #: Whether the decoder's LoRA adapter was on for this call; None: the decoder has none.
    adapter: bool | None = None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict; the grammar text itself is left out (its sha256 identifies it),
        and so is ``adapter`` for a decoder without one (plain models' records keep their bytes)."""
        data = asdict(self)
        data.pop("grammar", None)
        if self.adapter is None:
            data.pop("adapter")
        data["seconds"] = round(self.seconds, 4)
        return data


def grammar_sha256(grammar: str | None) -> str | None:
    return None if grammar is None else hashlib.sha256(grammar.encode("utf-8")).hexdigest()


class LineGuard(Protocol):
    """Checks an answer while it is decoded (``localbt.generation.stepguard.StepGuard``).

    ``checkpoint(text)``: a line the guard may refuse begins here (the decoder keeps a
    checkpoint, ``localbt.llm.rollback``). ``refuse(text)``: ``text`` ends with a finished line;
    True sends the decoder back to the last checkpoint to start that line differently.
    ``refuse_early(text)``: the same for the line ``text`` ends in, before it is finished (asked
    after every token of the line). At most ``retries`` refusals per checkpoint.
    """

    retries: int

    def checkpoint(self, text: str) -> bool: ...

    def refuse(self, text: str) -> bool: ...

    def refuse_early(self, text: str) -> bool: ...


@dataclass(frozen=True)
class Request:
    """The arguments of one ``Decoder.complete`` call, as the backend receives them."""

    prompt: str
    grammar: str | None
    max_tokens: int
    stop: Sequence[str]
    purpose: str
    sampling: Sampling | None
    guard: LineGuard | None


class Decoder(ABC):
    """A text generator; ``complete`` is greedy and appends one ``CallRecord`` to ``calls``.

    ``prompt_style`` is ``"completion"`` (base models: the prompt is continued as is) or
    ``"chat"`` (instruct models: the decoder wraps the prompt in the model's chat template).
    A backend implements ``_complete``; the signature of ``complete`` is written here only.
    """

    model_id: str
    prompt_style: str
    calls: list[CallRecord]
    #: Called with each ``CallRecord`` as it is recorded (``localbt generate``'s progress lines).
    on_call: Callable[[CallRecord], None] | None = None

    def complete(
        self,
        prompt: str,
        *,
        grammar: str | None = None,
        max_tokens: int,
        stop: Sequence[str] = (),
        purpose: str = "complete",
        sampling: Sampling | None = None,
        guard: LineGuard | None = None,
    ) -> Completion:
        """Greedy completion of ``prompt`` under GBNF ``grammar`` (None: free text), at most
        ``max_tokens`` tokens, cut at the first ``stop`` string; ``guard`` may refuse lines
        while they are decoded (backends that cannot go back ignore it)."""
        return self._complete(Request(prompt, grammar, max_tokens, stop, purpose, sampling, guard))

    @abstractmethod
    def _complete(self, request: Request) -> Completion:
        """The backend's answer to ``request``, returned through ``_record``."""

    def adapter_active(self) -> bool | None:
        """Whether the LoRA adapter applies to the next call; None: this decoder has none."""
        return None

    def set_adapter(self, active: bool) -> None:
        """Switch the decoder's LoRA adapter on or off for the calls that follow (the pipeline
        keeps close sources to the base model: ``GenerationSettings.adapter_below``). A decoder
        without an adapter has nothing to switch."""
        return None

    def _record(
        self,
        request: Request,
        completion: Completion,
        prompt: str,
        max_tokens: int,
        sampling: Sampling,
        refused: Sequence[str] = (),
        refused_tokens: int = 0,
    ) -> Completion:
        """Append the call's ``CallRecord`` to ``calls`` and return ``completion``. ``prompt`` is
        the text the model saw, ``max_tokens`` the budget it had, ``sampling`` what it used,
        ``refused`` the lines the guard sent back, ``refused_tokens`` the tokens spent on them."""
        record = CallRecord(
            purpose=request.purpose,
            prompt=prompt,
            output=completion.text,
            prompt_tokens=completion.prompt_tokens,
            completion_tokens=completion.completion_tokens,
            seconds=completion.seconds,
            grammar_sha256=grammar_sha256(request.grammar),
            model=self.model_id,
            finish_reason=completion.finish_reason,
            max_tokens=max_tokens,
            sampling=sampling.to_json(),
            grammar=request.grammar,
            refused=list(refused),
            refused_tokens=refused_tokens,
            adapter=self.adapter_active(),
        )
        self.calls.append(record)
        if self.on_call is not None:
            self.on_call(record)
        return completion
