"""Teach the packaged model the knowledge base's own procedures (``localbt train``).

The stages, each its own module:

* ``holdout``: which KB entries are evaluation tasks, left out of the training pairs so that
  ``localbt eval --holdout`` stays a measure of tasks the model never saw;
* ``pairs``: one training pair per (KB entry, retrieved neighbour): the neighbour's procedure as
  the source of the very Phase-Step prompt the pipeline sends, the entry's own procedure as the
  answer, written as the grammar would let the model write it;
* ``base``: the packaged GGUF read into a trainable transformers model, tokenized by llama.cpp
  itself (the tokens the decoder will see);
* ``trainer``: LoRA training with loss on the answer only, checkpoints and resume;
* ``adapter``: the trained LoRA written as a GGUF adapter that llama.cpp applies to the base.

Heavy imports (torch, transformers, peft, gguf) happen inside the functions that need them.
"""

from __future__ import annotations

from localbt.training.settings import TrainSettings

__all__ = ["TrainSettings", "train"]


def train(*args: object, **kwargs: object) -> object:
    """``localbt.training.trainer.train`` (imported on first call: it pulls in torch)."""
    from localbt.training.trainer import train as _train

    return _train(*args, **kwargs)  # type: ignore[arg-type]
