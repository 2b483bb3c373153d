"""The base model made trainable: the packaged GGUF read by transformers, tokenized by llama.cpp.

transformers reads a GGUF file into its own model class (dequantized to float32), so no
Hugging Face checkpoint is needed. The tokens come from llama.cpp's own tokenizer of the same
file, through the decoder's ``tokenize_prompt``: the adapter is then trained on exactly the
tokens it will be applied to at inference (a second tokenizer could split words differently).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from localbt import config
from localbt.errors import ModelError


@dataclass(frozen=True)
class TokenizedPair:
    """A pair's token ids: ``ids[:prompt_len]`` is the prompt, the rest the answer and EOS."""

    ids: tuple[int, ...]
    prompt_len: int

    @property
    def answer_len(self) -> int:
        return len(self.ids) - self.prompt_len


class LlamaTokenizer:
    """llama.cpp's tokenizer of a GGUF file (vocabulary only: no weights are loaded)."""

    def __init__(self, gguf: Path) -> None:
        try:
            import llama_cpp
        except ImportError as exc:  # pragma: no cover - set-up problem
            raise ModelError(f"llama-cpp-python is missing ({exc}); run `make setup`") from exc
        from localbt.llm.llama import _quiet_stderr

        with _quiet_stderr():
            self._llama = llama_cpp.Llama(model_path=str(gguf), vocab_only=True, verbose=False)
        self.eos = int(self._llama.token_eos())

    def pair(self, prompt: str, answer: str) -> TokenizedPair:
        """The prompt as ``create_completion`` evaluates it, then the answer's tokens and EOS."""
        from localbt.llm.fastdecode import tokenize_prompt

        head = tokenize_prompt(self._llama, prompt)
        tail = self._llama.tokenize(answer.encode("utf-8"), add_bos=False, special=False)
        return TokenizedPair(tuple(head) + tuple(tail) + (self.eos,), len(head))

    def close(self) -> None:
        self._llama.close()


_BASES: dict[tuple[str, int], Any] = {}


def load_trainable(gguf: Path, *, threads: int) -> Any:
    """The GGUF's weights as a float32 ``transformers`` causal LM, every weight frozen.

    Read once per process (about a minute for the 270M model); each call gets a deep copy,
    since LoRA is injected into the model it is given."""
    import copy

    config.force_offline()
    import torch

    torch.set_num_threads(threads)
    key = (str(gguf.resolve()), threads)
    if key not in _BASES:
        from transformers import AutoModelForCausalLM

        try:
            model = AutoModelForCausalLM.from_pretrained(
                str(gguf.parent), gguf_file=gguf.name, dtype=torch.float32
            )
        except (OSError, ValueError, KeyError, RuntimeError, ImportError) as exc:
            raise ModelError(f"transformers cannot read {gguf} for training: {exc}") from exc
        model.eval()
        for p in model.parameters():
            p.requires_grad_(False)
        _BASES.clear()  # one base at a time: each is about 1 GB of float32 weights
        _BASES[key] = model
    return copy.deepcopy(_BASES[key])


def with_lora(causal: Any, settings: Any) -> tuple[Any, int]:
    """``causal`` with LoRA of ``settings`` (a ``TrainSettings``) injected into its top
    ``settings.layers`` decoder layers (all when None), and the first adapted layer's index.
    Training, the adapter check and the benchmark all adapt the model through here."""
    from peft import LoraConfig, get_peft_model

    n_layers = int(causal.config.num_hidden_layers)
    first = 0 if settings.layers is None else max(0, n_layers - settings.layers)
    config = LoraConfig(
        r=settings.rank,
        lora_alpha=settings.alpha,
        lora_dropout=0.0,
        target_modules=list(settings.modules),
        layers_to_transform=list(range(first, n_layers)),
        bias="none",
    )
    return get_peft_model(causal, config), first
