"""The one place that touches llama-cpp-python's private ``Llama`` internals.

The fast decoder (``localbt.llm.fastdecode``) and the decoder (``localbt.llm.llama``) need what
``Llama`` keeps to itself: the model's vocabulary and token rules (``Llama._model``), the context
(``Llama._ctx``), the sizes cached at load (``Llama._n_ctx``, ``Llama._n_vocab``), the evaluated
tokens (``Llama._input_ids``) and whether the last logits are current (``Llama._requires_eval``).

Checked against llama-cpp-python 0.3.36 (the version pinned in pyproject.toml). A new release may
rename or change any of them: check every method here, then run ``tests/test_fastdecode.py``,
which holds the fast path to the bytes of ``create_completion``.
"""

from __future__ import annotations

import ctypes
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

__all__ = ["LlamaInternals"]


class LlamaInternals:
    """A ``llama_cpp.Llama`` seen from the inside. Public attributes (``n_tokens``, ``eval``,
    ``token_bos``, ...) are used on ``llama`` directly; only private ones go through here."""

    def __init__(self, llama: Any) -> None:
        self.llama = llama

    # --- the model: vocabulary and token rules ------------------------------------------------

    @property
    def vocab(self) -> Any:
        """The ``llama_vocab`` pointer the C API's samplers and token functions take."""
        return self.llama._model.vocab

    @property
    def n_vocab(self) -> int:
        return int(self.llama._n_vocab)

    @property
    def n_ctx(self) -> int:
        return int(self.llama._n_ctx)

    def n_ctx_train(self) -> int:
        """The context length the model was trained with."""
        return int(self.llama._model.n_ctx_train())

    def token_text(self, token: int) -> str:
        """A token's text as the vocabulary stores it (for chat templates' BOS/EOS strings)."""
        return str(self.llama._model.token_get_text(token))

    def token_cls(self) -> int:
        return int(self.llama._model.token_cls())

    def token_sep(self) -> int:
        return int(self.llama._model.token_sep())

    def adds_bos(self) -> bool:
        """True when the model's tokenizer puts a BOS (or CLS) token before a prompt."""
        return bool(self.llama._model.add_bos_token())

    def adds_eos(self) -> bool:
        """True when the model's tokenizer puts an EOS token after a prompt."""
        return bool(self.llama._model.add_eos_token())

    def detokenize(self, token: int) -> bytes:
        """One token's bytes as ``create_completion`` appends them (no special tokens' text)."""
        return bytes(self.llama._model.detokenize([token], special=False))

    def raw_piece(self, token: int) -> bytes:
        """One token's bytes without ``detokenize``'s rule of dropping a space after BOS."""
        import llama_cpp

        buf = (ctypes.c_char * 256)()
        n = llama_cpp.llama_token_to_piece(self.vocab, token, buf, 256, 0, False)
        return bytes(buf[: max(n, 0)])

    def is_end_of_generation(self, token: int) -> bool:
        """True for the end-of-text tokens (EOS, EOT, ...) that end a completion."""
        import llama_cpp

        return bool(llama_cpp.llama_vocab_is_eog(self.vocab, token))

    # --- the context: KV cache and logits -----------------------------------------------------

    def logits(self) -> np.ndarray:
        """The logits of the last evaluated token: a view of llama.cpp's buffer, not a copy."""
        import llama_cpp
        import numpy as np

        return np.ctypeslib.as_array(
            llama_cpp.llama_get_logits_ith(self.llama._ctx.ctx, -1), shape=(self.n_vocab,)
        )

    def evaluated_tokens(self) -> list[int]:
        """The tokens in the KV cache, in order (``Llama.generate`` compares prompts with them)."""
        return list(self.llama._input_ids.tolist())

    def logits_current(self) -> bool:
        """False when the last logits came from restored state, not from a live decode."""
        return not self.llama._requires_eval

    def mark_logits_stale(self) -> None:
        self.llama._requires_eval = True

    def drop_kv_from(self, n_past: int) -> bool:
        """Remove every KV cache entry from position ``n_past`` on; False when llama.cpp cannot.

        ``Llama.n_tokens`` is left alone: the caller sets it (it is public)."""
        return bool(self.llama._ctx.kv_cache_seq_rm(-1, n_past, -1))

    # --- the LoRA adapter ``Llama(lora_path=...)`` loaded ----------------------------------------

    def apply_adapter(self, on: bool) -> bool:
        """Apply the loaded adapter (at ``Llama.lora_scale``) or no adapter to the context; False
        when llama.cpp refuses, or when ``on`` asks for an adapter the model was loaded without.

        The KV cache still holds what the other weights computed: the caller resets it."""
        import llama_cpp

        ctx = self.llama._ctx.ctx
        adapter = self.llama._lora_adapter
        if not on:
            return int(llama_cpp.llama_set_adapters_lora(ctx, None, 0, None)) == 0
        if adapter is None:
            return False
        adapters = (llama_cpp.llama_adapter_lora_p_ctypes * 1)(adapter)
        scales = (ctypes.c_float * 1)(self.llama.lora_scale)
        return int(llama_cpp.llama_set_adapters_lora(ctx, adapters, 1, scales)) == 0
