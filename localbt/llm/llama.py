"""GGUF models through llama-cpp-python: greedy, seeded, grammar-constrained, every call recorded.

The weights are loaded once per decoder (``presets.load_decoder`` keeps one decoder per process).
The context is sized from the prompt plus the answer's bound: it starts at ``MIN_CTX`` and the
model is re-created with a larger context only when a request needs one.

A prompt is evaluated in two batches, always: everything up to its last blank line (the source
procedure, which a job's Phase-Step call and all its expansion calls share, and so do jobs
adapted from the same source), then the rest (the target's lines). llama.cpp's CPU kernels give
a token's logits bits that depend on how the batches were cut (measured: 21 of 52 cuts of one
prompt changed the last logits, by up to 0.84), so the cut is a function of the prompt alone;
then a first batch kept in the KV cache from an earlier call is exactly the batch this call
would evaluate, and reusing it changes no answer, whatever the call order
(``tests/test_llama_prefix.py``; ``reuse_prefix=False`` evaluates both batches every call, with
the same bytes out). A LoRA adapter loaded with the model can be switched off and on between
calls (``set_adapter``); a switch empties the cache, which the other weights computed.

The decode loop itself lives in ``_decode`` alone: it uses ``localbt.llm.fastdecode.greedy_decode``
(``LOCALBT_DECODE=llama`` forces llama-cpp-python's own ``create_completion``, the reference the
fast loop is tested against). Private ``Llama`` attributes are read through
``localbt.llm.llama_internals`` only.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import time
import weakref
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from localbt import config
from localbt.errors import DecodeError, ModelError
from localbt.llm.base import (
    FINISH_LENGTH,
    FINISH_STOP,
    CallRecord,
    Completion,
    Decoder,
    LineGuard,
    Request,
    Sampling,
)
from localbt.llm.fastdecode import greedy_decode
from localbt.llm.llama_internals import LlamaInternals
from localbt.llm.sampler import parse_grammar

#: Smallest context a decoder is created with; grown in steps of ``CTX_STEP``.
MIN_CTX = 2048
CTX_STEP = 1024
DECODE_ENV = "LOCALBT_DECODE"


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """llama.cpp prints its load log on fd 2 from C; keep the user's terminal clean."""
    try:
        fd = os.dup(2)
    except OSError:  # pragma: no cover - no stderr at all
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


class LlamaDecoder(Decoder):
    """A loaded GGUF model. ``prompt_style`` "chat" wraps prompts in the model's chat template."""

    def __init__(
        self,
        model_path: str | os.PathLike[str],
        *,
        model_id: str | None = None,
        prompt_style: str = "completion",
        threads: int | None = None,
        sampling: Sampling | None = None,
        seed: int = config.SEED,
        adapter: str | os.PathLike[str] | None = None,
        reuse_prefix: bool = True,
    ) -> None:
        path = Path(model_path)
        if not path.is_file():
            raise ModelError(f"model file {path} does not exist")
        if adapter is not None and not Path(adapter).is_file():
            raise ModelError(f"LoRA adapter {adapter} does not exist")
        if prompt_style not in ("completion", "chat"):
            raise ModelError(f"prompt style {prompt_style!r} must be 'completion' or 'chat'")
        self.path = path
        #: A GGUF LoRA adapter applied on top of the weights (``localbt train`` writes them).
        self.adapter = Path(adapter) if adapter is not None else None
        #: Whether the adapter applies to the next call (``set_adapter``); on when loaded.
        self._adapter_on = self.adapter is not None
        #: Keep the first batch of a prompt (module doc) for the next call that starts with it.
        self.reuse_prefix = reuse_prefix
        #: The tokens of the first batch whose KV the cache holds at positions 0.. (or none).
        self._cached_prefix: tuple[int, ...] = ()
        #: Prompt tokens evaluated and prompt tokens sent, over every call (what reuse saved).
        self.prompt_tokens_evaluated = 0
        self.prompt_tokens_sent = 0
        self.model_id = model_id or path.stem
        self.prompt_style = prompt_style
        self.threads = threads if threads is not None else config.threads()
        self.sampling = sampling or Sampling()
        self.seed = seed
        self.calls: list[CallRecord] = []
        self._llama: Any = None
        self._n_ctx = 0
        self._n_ctx_train = 0
        self._chat: Any = None
        self._load(MIN_CTX)

    # --- loading -----------------------------------------------------------------------------

    def close(self) -> None:
        """Free the model and its context now (also done for every open decoder at exit)."""
        llama, self._llama = self._llama, None
        if llama is not None:
            llama.close()

    def _load(self, n_ctx: int) -> None:
        try:
            import llama_cpp
        except ImportError as exc:  # pragma: no cover - set-up problem
            raise ModelError(f"llama-cpp-python is missing ({exc}); run `make setup`") from exc
        self._llama = None  # free the old context first
        self._cached_prefix = ()
        try:
            with _quiet_stderr():
                llama = llama_cpp.Llama(
                    model_path=str(self.path),
                    n_ctx=n_ctx,
                    n_batch=512,
                    n_threads=self.threads,
                    n_threads_batch=self.threads,
                    seed=self.seed,
                    verbose=False,
                    logits_all=False,
                    use_mmap=True,
                    lora_path=str(self.adapter) if self.adapter is not None else None,
                )
        except (ValueError, RuntimeError, OSError) as exc:
            what = f" with adapter {self.adapter}" if self.adapter is not None else ""
            raise ModelError(
                f"cannot load model {self.path}{what}: not a usable GGUF ({exc})"
            ) from exc
        self._llama = llama
        _OPEN.add(self)
        if self.adapter is not None and not self._adapter_on:
            self._switch_adapter(False)  # a grown context keeps the adapter's state
        self._n_ctx = llama.n_ctx()
        self._n_ctx_train = LlamaInternals(llama).n_ctx_train()
        if self.prompt_style == "chat" and self._chat is None:
            self._chat = self._chat_formatter(llama)

    def _chat_formatter(self, llama: Any) -> Any:
        from llama_cpp.llama_chat_format import Jinja2ChatFormatter

        template = llama.metadata.get("tokenizer.chat_template")
        if not template:
            raise ModelError(f"model {self.path.name} has no chat template; prompt it as 'completion'")

        def token_text(key: str) -> str:
            tid = llama.metadata.get(key)
            if tid is None:
                return ""
            return LlamaInternals(llama).token_text(int(tid))

        return Jinja2ChatFormatter(
            template=template,
            eos_token=token_text("tokenizer.ggml.eos_token_id"),
            bos_token=token_text("tokenizer.ggml.bos_token_id"),
            add_generation_prompt=True,
        )

    def _ensure_ctx(self, needed: int) -> None:
        if needed <= self._n_ctx:
            return
        # Never beyond the model's training context: there the budget shrinks instead, and a
        # cut answer keeps its complete prefix (generation.answer.read_answer).
        limit = max(self._n_ctx_train or needed, MIN_CTX)
        size = min(max(MIN_CTX, -(-needed // CTX_STEP) * CTX_STEP), limit)
        if size > self._n_ctx:
            self._load(size)

    # --- the adapter ---------------------------------------------------------------------------

    def adapter_active(self) -> bool | None:
        return None if self.adapter is None else self._adapter_on

    def set_adapter(self, active: bool) -> None:
        if self.adapter is None or active == self._adapter_on:
            return
        self._switch_adapter(active)
        self._adapter_on = active

    def _switch_adapter(self, active: bool) -> None:
        if not LlamaInternals(self._llama).apply_adapter(active):
            state = "on" if active else "off"
            raise ModelError(f"llama.cpp cannot switch the adapter {self.adapter} {state}")
        self._forget_cache()  # the cache holds what the other weights computed

    # --- prompting ---------------------------------------------------------------------------

    def format_prompt(self, prompt: str) -> str:
        """The exact text the model sees: the prompt itself, or the chat-templated user turn."""
        if self.prompt_style != "chat":
            return prompt
        result = self._chat(messages=[{"role": "user", "content": prompt}])
        return str(result.prompt)

    def tokenize(self, text: str) -> list[int]:
        special = self.prompt_style == "chat"
        return list(self._llama.tokenize(text.encode("utf-8"), add_bos=True, special=special))

    # --- decoding ----------------------------------------------------------------------------

    def _complete(self, request: Request) -> Completion:
        purpose, max_tokens = request.purpose, request.max_tokens
        if max_tokens < 1:
            raise DecodeError(f"{purpose}: max_tokens must be at least 1, got {max_tokens}")
        sampling = request.sampling or self.sampling
        text_in = self.format_prompt(request.prompt)
        tokens = self.tokenize(text_in)
        needed = len(tokens) + max_tokens + 1
        self._ensure_ctx(needed)
        budget = max_tokens
        if needed > self._n_ctx:
            budget = self._n_ctx - len(tokens) - 1
            if budget < 1:
                raise DecodeError(
                    f"{purpose}: the prompt ({len(tokens)} tokens) does not fit the context of "
                    f"{self.model_id} ({self._n_ctx} tokens)"
                )
        start = time.perf_counter()
        stats: dict[str, int] = {}
        first = self._first_batch(tokens, text_in)
        n_out, text, finish = self._decode(
            tokens, request.grammar, budget, request.stop, sampling, request.guard, stats, first
        )
        seconds = time.perf_counter() - start
        self.prompt_tokens_sent += len(tokens)
        self.prompt_tokens_evaluated += stats.get("prefix_evaluated", 0) + stats.get(
            "prompt_evaluated", len(tokens)
        )
        completion = Completion(text, len(tokens), n_out, seconds=seconds, finish_reason=finish)
        refused = getattr(request.guard, "refused", ())
        return self._record(
            request, completion, text_in, budget, sampling, refused, stats.get("discarded", 0)
        )

    def check_grammar(self, grammar: str) -> None:
        """Compile ``grammar`` against this model's vocabulary; ``DecodeError`` if llama.cpp
        rejects it (``LlamaGrammar.from_string`` alone does not parse anything)."""
        import llama_cpp

        with _quiet_stderr():
            sampler = parse_grammar(LlamaInternals(self._llama).vocab, grammar)
        llama_cpp.llama_sampler_free(sampler)

    def _compile(self, grammar: str) -> Any:
        from llama_cpp import LlamaGrammar

        self.check_grammar(grammar)
        return LlamaGrammar.from_string(grammar, verbose=False)

    def _first_batch(self, tokens: list[int], text: str) -> int:
        """How many of ``tokens`` (the prompt ``text``) make its first batch: the tokens of the
        text up to its last blank line, when they begin ``tokens`` (0: one batch)."""
        cut = text.rfind("\n\n")
        if cut <= 0:
            return 0
        head = self.tokenize(text[: cut + 2])
        return len(head) if 0 < len(head) < len(tokens) and tokens[: len(head)] == head else 0

    def _evaluate_prefix(self, tokens: list[int], n: int, stats: dict[str, int]) -> None:
        """Leave the cache holding exactly the prompt's first batch (``n`` tokens): kept from
        an earlier call when it is the same batch, else evaluated now. The decode loop
        evaluates the rest."""
        llama = self._llama
        internals = LlamaInternals(llama)
        head = tuple(tokens[:n])
        reuse = self.reuse_prefix and n > 0 and head == self._cached_prefix and llama.n_tokens >= n
        if reuse and internals.drop_kv_from(n):
            llama.n_tokens = n
            internals.mark_logits_stale()
            stats["prefix_reused"] = n
            return
        llama.reset()
        self._cached_prefix = ()
        if n:
            llama.eval(list(head))
            self._cached_prefix = head
            stats["prefix_evaluated"] = n

    def _forget_cache(self) -> None:
        self._llama.reset()
        self._cached_prefix = ()

    def _decode(
        self,
        tokens: list[int],
        grammar: str | None,
        max_tokens: int,
        stop: Sequence[str],
        sampling: Sampling,
        guard: LineGuard | None = None,
        stats: dict[str, int] | None = None,
        first_batch: int = 0,
    ) -> tuple[int, str, str]:
        """The one decode loop: greedy, the prompt in two batches, the first ``first_batch``
        tokens kept from an earlier call when they are the same (module doc). Returns
        (tokens out, text, finish).

        ``guard`` works on the fast path only; ``LOCALBT_DECODE=llama`` (llama-cpp-python's
        own loop, kept as the reference) decodes without it, from an empty cache, the prompt in
        one batch."""
        llama = self._llama
        if os.environ.get(DECODE_ENV, "auto") != "llama":
            try:
                self._evaluate_prefix(tokens, first_batch, stats if stats is not None else {})
                out, text, finish = greedy_decode(
                    llama,
                    tokens,
                    grammar,
                    max_tokens,
                    stop,
                    frequency_penalty=sampling.frequency_penalty,
                    presence_penalty=sampling.presence_penalty,
                    repeat_penalty=sampling.repeat_penalty,
                    stats=stats,
                    guard=guard,
                )
            except BaseException:
                self._forget_cache()  # a call cut short leaves no half-known cache behind
                raise
            return len(out), text, finish
        self._forget_cache()
        compiled = self._compile(grammar) if grammar is not None else None
        # Every sampling parameter is set: create_completion's defaults sample at 0.8 and cut
        # with top-k/top-p/min-p; at temperature 0 the choice is the arg-max either way.
        result = llama.create_completion(
            prompt=tokens,
            max_tokens=max_tokens,
            temperature=0.0,
            top_p=1.0,
            min_p=0.0,
            typical_p=1.0,
            top_k=0,
            tfs_z=1.0,
            mirostat_mode=0,
            frequency_penalty=sampling.frequency_penalty,
            presence_penalty=sampling.presence_penalty,
            repeat_penalty=sampling.repeat_penalty,
            seed=self.seed,
            stop=list(stop),
            grammar=compiled,
            logit_bias=None,
            stream=False,
            echo=False,
        )
        choice = result["choices"][0]
        finish = FINISH_LENGTH if choice.get("finish_reason") == "length" else FINISH_STOP
        return int(result["usage"]["completion_tokens"]), str(choice["text"]), finish


#: Decoders with a loaded model. llama-cpp-python frees its model in ``__del__``, which at
#: interpreter shutdown can run after the module's C bindings are gone and then prints a
#: traceback; closing every open decoder from ``atexit`` frees them while everything still exists.
_OPEN: weakref.WeakSet[LlamaDecoder] = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    for decoder in list(_OPEN):
        with contextlib.suppress(Exception):
            decoder.close()
