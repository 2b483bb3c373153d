"""localbt: robot behavior trees from one-line tasks, generated offline by a local LLM.

The Python API (docs/api.md) is importable from here; each name is loaded on first use, so
``import localbt`` (and the CLI's start-up) stays light::

    from localbt import Pipeline, write_tree, to_xml
    result = Pipeline().generate("Desktop assembly")
    write_tree("desktop.json", result.tree)
"""

from __future__ import annotations

import importlib
from typing import Any

from localbt.config import VERSION as __version__

#: Public name -> the module that defines it.
_API = {
    "Pipeline": "localbt.pipeline",
    "GenerationResult": "localbt.pipeline",
    "TaskTree": "localbt.tree",
    "Node": "localbt.tree",
    "read_tree": "localbt.formats.treejson",
    "write_tree": "localbt.formats.treejson",
    "parse_tree": "localbt.formats.treejson",
    "to_xml": "localbt.formats.btcpp_write",
    "from_xml": "localbt.formats.btcpp_read",
    "render": "localbt.formats.dispatch",
    "tick": "localbt.formats.ticking",
    "load_kb": "localbt.kb.store",
    "get_retriever": "localbt.kb.retrieve",
    "read_jobs": "localbt.batch.jobs",
    "run_batch": "localbt.batch.runner",
    "load_decoder": "localbt.llm.presets",
    "FakeDecoder": "localbt.llm.fake",
    "LocalBTError": "localbt.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'localbt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
