"""The knobs of one training run; all of them go into the adapter's metadata and the manifest."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from localbt.errors import UsageError

#: How each entry's neighbours are put in order before the first is taken
#: (``TrainSettings.source_order``): retrieval's order, or the learned source ranker's, which is
#: the order in which the pipeline picks a held-out task's source.
SOURCE_ORDERS = ("retrieval", "learned")
#: The number formats training computes in (``TrainSettings.precision``).
PRECISIONS = ("bfloat16", "float32")
#: The projections LoRA adapts, by their transformers names (Gemma 3; Llama-like models too).
DEFAULT_MODULES = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj")


@dataclass(frozen=True)
class TrainSettings:
    """One training run. ``layers`` counts decoder layers from the top (None: all of them).

    Why these defaults: rank 16 on every projection is the usual LoRA set-up for a small model;
    a learning rate of 2e-4 with AdamW and linear decay converges within one pass over the
    shipped KB's pairs; one pair per forward pass (no padding) keeps the arithmetic, and so the
    adapter bytes, independent of how pairs would be batched.
    """

    rank: int = 16
    alpha: float = 32.0
    layers: int | None = None
    modules: tuple[str, ...] = DEFAULT_MODULES
    learning_rate: float = 2e-4
    warmup_steps: int = 10
    epochs: float = 1.0
    #: Pairs whose gradients are summed into one optimizer step.
    accumulation: int = 8
    #: Retrieved neighbours (other tasks) that each prompt one pair of an entry: the pipeline
    #: adapts its first ``best_of`` sources, so the model should learn from more than the first.
    sources_per_entry: int = 1
    #: Only neighbours whose retrieval similarity is below this prompt a pair (None: any).
    #: With the pipeline's ``adapter_below`` the adapter decodes only such sources, so it
    #: should learn from them: the entry's first far neighbour replaces its close ones.
    source_below: float | None = None
    #: "learned": the neighbours in the learned source ranker's order (the pipeline's order for
    #: a task the KB does not hold), so the adapter learns from the sources it will be given;
    #: "retrieval": retrieval's order.
    source_order: str = "retrieval"
    #: At most this many pairs (the first after a seeded shuffle); None: every pair.
    max_pairs: int | None = None
    #: Pairs longer than this many tokens (prompt and answer) are left out.
    max_tokens: int = 768
    seed: int = 0
    threads: int = 2
    #: The matrix products' number format: "bfloat16" (autocast; the LoRA weights and the
    #: optimizer stay float32) trains about 1.8x faster than "float32" on CPUs with bf16
    #: instructions (scripts/bench_train.py, docs/training.md); the two's losses at the first
    #: step differ by under 0.01 nats per token.
    precision: str = "bfloat16"
    #: Optimizer steps between two checkpoints.
    checkpoint_every: int = 10
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        checks = (
            ("rank", self.rank >= 1),
            ("alpha", self.alpha > 0),
            ("layers", self.layers is None or self.layers >= 1),
            ("learning_rate", self.learning_rate > 0),
            ("warmup_steps", self.warmup_steps >= 0),
            ("epochs", self.epochs > 0),
            ("accumulation", self.accumulation >= 1),
            ("sources_per_entry", self.sources_per_entry >= 1),
            ("source_below", self.source_below is None or 0 < self.source_below <= 1),
            ("max_pairs", self.max_pairs is None or self.max_pairs >= 1),
            ("max_tokens", self.max_tokens >= 16),
            ("threads", self.threads >= 1),
            ("checkpoint_every", self.checkpoint_every >= 1),
        )
        for name, ok in checks:
            if not ok:
                raise UsageError(f"training setting {name}={getattr(self, name)!r} is out of range")
        if self.source_order not in SOURCE_ORDERS:
            raise UsageError(
                f"training setting source_order={self.source_order!r}: expected one of "
                + ", ".join(SOURCE_ORDERS)
            )
        if self.precision not in PRECISIONS:
            raise UsageError(
                f"training setting precision={self.precision!r}: expected one of "
                + ", ".join(PRECISIONS)
            )
        if not self.modules:
            raise UsageError("training setting modules is empty")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> TrainSettings:
        """The settings ``as_dict`` wrote (an adapter's metadata, a run's manifest)."""
        known = {f.name for f in fields(cls)}
        kept = {k: v for k, v in values.items() if k in known}
        if "modules" in kept:
            kept["modules"] = tuple(kept["modules"])
        return cls(**kept)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, in a fixed key order (it is hashed into the run's identity)."""
        out = asdict(self)
        out["modules"] = list(self.modules)
        return out
