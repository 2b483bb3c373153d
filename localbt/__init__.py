"""localbt: robot behavior trees from one-line tasks, generated offline by a local LLM."""

from localbt.config import VERSION as __version__

__all__ = ["__version__"]
