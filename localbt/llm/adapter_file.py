"""Reading a GGUF LoRA adapter's identity: what it was trained on and how it applies.

The decoder side of ``localbt.training.adapter`` (which writes them): a preset or a
``models/NAME.lora.gguf`` file names its base model in the ``localbt.base_model`` key, and
its sha256 in ``localbt.base_sha256``, so an adapter is never applied to another base.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from localbt.errors import ModelError

#: Prefix of the metadata keys localbt adds to an adapter.
META_PREFIX = "localbt."


def read_metadata(path: Path) -> dict[str, Any]:
    """An adapter's ``localbt.*`` keys (each a JSON value), its alpha and its tensor count."""
    import gguf

    try:
        reader = gguf.GGUFReader(str(path))
    except (OSError, ValueError) as exc:
        raise ModelError(f"{path} is not a GGUF adapter: {exc}") from None
    out: dict[str, Any] = {}
    for key, field in reader.fields.items():
        if key.startswith(META_PREFIX):
            raw = bytes(field.parts[field.data[0]]).decode("utf-8", "replace")
            try:
                out[key[len(META_PREFIX) :]] = json.loads(raw)
            except ValueError:
                raise ModelError(f"{path}: adapter key {key} is not JSON") from None
    kind = reader.fields.get("general.type")
    if kind is None or bytes(kind.parts[kind.data[0]]).decode() != "adapter":
        raise ModelError(f"{path} is a GGUF file but not an adapter (general.type)")
    alpha = reader.fields.get("adapter.lora.alpha")
    out["alpha"] = float(alpha.parts[alpha.data[0]][0]) if alpha is not None else None
    out["tensors"] = len(reader.tensors)
    return out
