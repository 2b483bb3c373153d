"""Does llama.cpp compute what was trained? The answer's log-probability on both sides.

Training runs in transformers on float32 weights dequantized from the GGUF; inference runs in
llama.cpp on the quantized weights with the GGUF adapter on top. If the adapter file's tensor
names, shapes or scale were wrong, or the quantization gap swallowed the adapter's effect, the
two would disagree about how likely the learned answer is. Measured on the shipped adapter
(docs/training.md): they agree to within 0.01 nats per token.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from localbt.llm.adapter_file import read_metadata
from localbt.training.adapter import TENSOR_NAMES
from localbt.training.base import TokenizedPair, with_lora
from localbt.training.settings import TrainSettings


def llama_answer_logprob(gguf: Path, adapter: Path | None, pair: TokenizedPair) -> float:
    """Mean log-probability per answer token that llama.cpp gives ``pair``'s answer after its
    prompt (the base ``gguf`` alone when ``adapter`` is None)."""
    import llama_cpp
    import numpy as np

    from localbt.llm.llama import _quiet_stderr

    with _quiet_stderr():
        llm = llama_cpp.Llama(
            model_path=str(gguf),
            n_ctx=max(512, len(pair.ids) + 16),
            n_threads=2,
            logits_all=True,
            verbose=False,
            lora_path=str(adapter) if adapter is not None else None,
        )
    try:
        llm.eval(list(pair.ids))
        scores = np.asarray(llm.scores[: len(pair.ids)], dtype=np.float64)
    finally:
        llm.close()
    rows = scores[pair.prompt_len - 1 : len(pair.ids) - 1]
    top = rows.max(axis=1, keepdims=True)
    log_z = top[:, 0] + np.log(np.exp(rows - top).sum(axis=1))
    picked = rows[np.arange(len(rows)), list(pair.ids[pair.prompt_len :])]
    return float((picked - log_z).mean())


def load_adapter_into(causal: Any, adapter: Path) -> Any:
    """``causal`` (a transformers model read from the adapter's base GGUF) with the LoRA
    weights of the GGUF ``adapter`` file injected, as peft would have them after training."""
    import gguf
    import numpy as np
    import torch

    net, _ = with_lora(causal, TrainSettings.from_dict(read_metadata(adapter)["settings"]))
    module_of = {v: k for k, v in TENSOR_NAMES.items()}
    named = dict(net.named_parameters())
    for tensor in gguf.GGUFReader(str(adapter)).tensors:
        _, layer, name, _, ab = tensor.name.split(".")  # blk.N.attn_q.weight.lora_a
        key = (
            f"base_model.model.model.layers.{layer}.{module_of[name]}"
            f".lora_{ab[-1].upper()}.default.weight"
        )
        values = np.asarray(tensor.data, dtype=np.float32).reshape(named[key].shape)
        with torch.no_grad():
            named[key].copy_(torch.from_numpy(values))
    return net


def transformers_answer_logprob(model: Any, pair: TokenizedPair) -> float:
    """The same figure from a transformers model (float32 forward pass)."""
    import torch

    with torch.no_grad():
        logits = model(input_ids=torch.tensor(pair.ids)[None]).logits[0].double()
    logp = torch.log_softmax(logits[pair.prompt_len - 1 : -1], dim=-1)
    answer = torch.tensor(pair.ids[pair.prompt_len :])[:, None]
    return float(logp.gather(1, answer).mean())
