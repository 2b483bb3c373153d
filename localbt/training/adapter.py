"""A trained LoRA as a GGUF adapter that llama.cpp applies on top of the base model.

llama.cpp's adapter format: ``general.type = "adapter"``, ``adapter.type = "lora"``,
``adapter.lora.alpha``, and per adapted weight two tensors named after the base tensor,
``<name>.lora_a`` (rank x in) and ``<name>.lora_b`` (out x rank); the applied scale is
alpha / rank. The file also carries ``localbt.*`` keys, each a JSON value: the base model's
sha256, the KB hash, the training data's hash and the settings, so an adapter says what it was
made from (``localbt.llm.adapter_file`` reads them).

Written with the ``gguf`` package directly (no converter script): the mapping from the
transformers module names to llama.cpp's tensor names is the table below.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from localbt.errors import ModelError
from localbt.llm.adapter_file import META_PREFIX

#: transformers module (inside a decoder layer) -> llama.cpp tensor name (inside ``blk.N``).
TENSOR_NAMES = {
    "self_attn.q_proj": "attn_q",
    "self_attn.k_proj": "attn_k",
    "self_attn.v_proj": "attn_v",
    "self_attn.o_proj": "attn_output",
    "mlp.gate_proj": "ffn_gate",
    "mlp.up_proj": "ffn_up",
    "mlp.down_proj": "ffn_down",
}
_PEFT_NAME = re.compile(r"(?:^|\.)layers\.(\d+)\.(.+)\.lora_([AB])(?:\.default)?\.weight$")


def gguf_tensor_name(peft_name: str) -> str:
    """``...layers.3.self_attn.q_proj.lora_A.weight`` -> ``blk.3.attn_q.weight.lora_a``."""
    m = _PEFT_NAME.search(peft_name)
    if m is None or m.group(2) not in TENSOR_NAMES:
        raise ModelError(f"LoRA tensor {peft_name!r} has no llama.cpp name")
    layer, module, ab = m.groups()
    return f"blk.{layer}.{TENSOR_NAMES[module]}.weight.lora_{ab.lower()}"


def write_adapter(
    path: Path,
    lora: Mapping[str, Any],
    *,
    architecture: str,
    alpha: float,
    metadata: Mapping[str, Any],
) -> Path:
    """Write ``lora`` (peft state-dict names -> tensors) as a GGUF LoRA, atomically, in F16.

    Tensors go in sorted llama.cpp-name order and metadata in sorted key order, so the same
    weights and metadata give the same bytes."""
    import gguf
    import numpy as np

    tensors = {gguf_tensor_name(name): value for name, value in lora.items()}
    if not tensors:
        raise ModelError("no LoRA tensors to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        writer = gguf.GGUFWriter(tmp, arch=architecture)
        writer.add_type(gguf.GGUFType.ADAPTER)
        writer.add_string(gguf.Keys.Adapter.TYPE, "lora")
        writer.add_float32(gguf.Keys.Adapter.LORA_ALPHA, float(alpha))
        for key in sorted(metadata):
            writer.add_string(META_PREFIX + key, json.dumps(metadata[key], sort_keys=True))
        for name in sorted(tensors):
            array = tensors[name].detach().to("cpu").float().numpy().astype(np.float16)
            writer.add_tensor(name, np.ascontiguousarray(array))
        writer.write_header_to_file()
        writer.write_kv_data_to_file()
        writer.write_tensors_to_file()
        writer.close()
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
