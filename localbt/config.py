"""Defaults in one place, so that every module and the manifest agree on them."""

from __future__ import annotations

import os
from pathlib import Path

from localbt.errors import UsageError

#: Program version; also written into every batch manifest and index manifest.
VERSION = "0.1.0"

#: The repository root: the shipped ``kb/`` and ``models/`` are read from the checkout (the
#: package is installed editable); ``$LOCALBT_KB`` and ``$LOCALBT_MODELS`` point elsewhere.
PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent

#: Decoding defaults (paper section 4.1: temperature 0, frequency penalty 0.2).
DEFAULT_THREADS = 2
THREADS_ENV = "LOCALBT_THREADS"
TEMPERATURE = 0.0
SEED = 0

#: Robot capability list L of the paper (section 4.1).
DEFAULT_VERBS: tuple[str, ...] = ("pick", "drop", "push", "pull", "rotate", "move", "place")

#: Recursive expansion stops at this depth (paper: "until all sub-tasks are primitive").
DEFAULT_EXPAND_DEPTH = 3

#: Cache directory for assembled models and persisted indexes.
CACHE_ENV = "LOCALBT_CACHE"
#: Folders that replace the shipped ``kb/`` and ``models/``.
KB_ENV = "LOCALBT_KB"
MODELS_ENV = "LOCALBT_MODELS"


def default_kb_dir() -> Path:
    return Path(os.environ.get(KB_ENV, REPO_DIR / "kb"))


def models_dir() -> Path:
    return Path(os.environ.get(MODELS_ENV, REPO_DIR / "models"))


def cache_dir() -> Path:
    base = os.environ.get(CACHE_ENV)
    if base:
        return Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "localbt"


def threads() -> int:
    """Decoder threads: ``LOCALBT_THREADS`` or 2."""
    raw = os.environ.get(THREADS_ENV)
    if not raw:
        return DEFAULT_THREADS
    try:
        value = int(raw)
    except ValueError:
        raise UsageError(f"{THREADS_ENV}={raw!r} is not a whole number") from None
    if value < 1:
        raise UsageError(f"{THREADS_ENV}={raw!r} must be at least 1")
    return value


def force_offline() -> None:
    """Make every Hugging Face library refuse the network; called before any model import."""
    for key in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE", "HF_DATASETS_OFFLINE"):
        os.environ[key] = "1"
    os.environ.setdefault("HF_HUB_DISABLE_TELEMETRY", "1")
    os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
    # Loading bars and advisory warnings would land in the user's terminal and in logs.
    os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")
    os.environ.setdefault("TRANSFORMERS_VERBOSITY", "error")
    os.environ.setdefault("TRANSFORMERS_NO_ADVISORY_WARNINGS", "1")
