"""Language-model backends behind one small contract (``base.Decoder``).

Nothing here imports llama_cpp at module level: ``llama.LlamaDecoder`` does so when it loads.
"""

from localbt.llm.base import CallRecord, Completion, Decoder, Sampling
from localbt.llm.fake import FakeDecoder

__all__ = ["CallRecord", "Completion", "Decoder", "FakeDecoder", "Sampling"]
