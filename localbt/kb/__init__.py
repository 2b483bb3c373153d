"""The knowledge base: source trees on disk (``store``), their embeddings (``embedding``), the
FAISS index over them (``index``), source-task selection (``retrieve``) and BehaviorTree.CPP
import (``importer``).

Every module is light to import: numpy, faiss and the sentence encoder's model load inside
functions, on first use.
"""

from __future__ import annotations

from localbt.kb.store import KnowledgeBase, load_kb

__all__ = ["KnowledgeBase", "load_kb"]
