"""Defaults in one place, so that every module and the manifest agree on them."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from localbt.errors import UsageError

#: Program version; also written into every batch manifest and index manifest.
VERSION = "0.1.0"

#: The repository root when the package runs from a source checkout (site-packages otherwise).
PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent

#: The shipped knowledge base and preset registry: ``kb/`` and ``models/`` at the repository's
#: top level, mapped into the wheel as these data packages (pyproject.toml, ``package-dir``).
KB_PACKAGE = "localbt.kb_data"
PRESETS_PACKAGE = "localbt.presets_data"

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


def shipped_dir(package: str, folder: str) -> Path:
    """Where a shipped data folder is: the checkout's own ``folder`` when the package runs from a
    source checkout (so a checkout on PYTHONPATH never reads another installation's copy), else
    the installed package data, found with importlib.resources."""
    checkout = REPO_DIR / folder
    if (REPO_DIR / "pyproject.toml").is_file() and checkout.is_dir():
        return checkout
    try:
        root = resources.files(package)
    except ModuleNotFoundError:
        return checkout  # reading it then fails with a message that names this folder
    # A wheel installed into a folder gives a real path; a zipped install is not supported.
    return Path(str(root))


def in_installed_package(folder: str | Path) -> bool:
    """True for a folder inside an installed package (a wheel's data, not a checkout), which
    localbt must not write: site-packages may be read-only and is replaced on upgrade."""
    if (REPO_DIR / "pyproject.toml").is_file():
        return False
    return Path(folder).resolve().is_relative_to(PACKAGE_DIR)


def default_kb_dir() -> Path:
    """The KB folder: ``$LOCALBT_KB`` (``--kb`` wins over both), else the shipped one."""
    raw = os.environ.get(KB_ENV)
    return Path(raw) if raw else shipped_dir(KB_PACKAGE, "kb")


def models_dir() -> Path:
    """The preset registry's folder and users' GGUF files: ``$LOCALBT_MODELS``, else shipped."""
    raw = os.environ.get(MODELS_ENV)
    return Path(raw) if raw else shipped_dir(PRESETS_PACKAGE, "models")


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
