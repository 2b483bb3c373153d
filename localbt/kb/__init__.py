"""The knowledge base: source trees on disk (``store``), their embeddings (``embedding``), the
FAISS index over them (``index``), source-task selection (``retrieve``) and BehaviorTree.CPP
import (``importer``).

Only ``store`` is light; the other modules import numpy/faiss/the encoder inside functions.
"""

from __future__ import annotations

from localbt.kb.store import KnowledgeBase, load_kb

__all__ = ["KnowledgeBase", "load_kb"]
