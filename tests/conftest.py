"""Shared fixtures. Heavy parts (the encoder, the GGUF models) load once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# Property tests are derandomized (same examples every run: CI cannot turn red by chance) and
# have no per-example deadline (CI machines are shared and slow).
settings.register_profile(
    "localbt",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("localbt")

REPO = Path(__file__).resolve().parents[1]
BTGENBOT = REPO / "tests" / "data" / "btgenbot" / "bt_dataset.json"

#: Fixtures that load the sentence encoder (torch): a test using one, even through another
#: fixture, gets the ``encoder`` marker, so that ``make test-fast`` skips it without each test
#: having to be marked by hand.
ENCODER_FIXTURES = frozenset({"encoder"})


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if ENCODER_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.encoder)


@pytest.fixture(scope="session")
def btgenbot_path() -> Path:
    """The real BTGenBot data set, vendored with its MIT licence in tests/data/btgenbot/."""
    if not BTGENBOT.is_file():
        pytest.fail(f"{BTGENBOT} is missing: the BTGenBot tests read the real data set from there")
    return BTGENBOT


@pytest.fixture(scope="session")
def encoder():  # type: ignore[no-untyped-def]
    from localbt.encoder import get_encoder

    return get_encoder()


@pytest.fixture(scope="session")
def gemma():  # type: ignore[no-untyped-def]
    """The packaged default model, loaded through llama.cpp once for the whole session."""
    from localbt.llm.presets import load_decoder

    return load_decoder("gemma-3-270m")


@pytest.fixture(scope="session")
def smollm():  # type: ignore[no-untyped-def]
    from localbt.llm.presets import load_decoder

    return load_decoder("smollm2-135m")


@pytest.fixture(params=["gemma-3-270m", "smollm2-135m"], scope="session")
def packaged_decoder(request):  # type: ignore[no-untyped-def]
    from localbt.llm.presets import load_decoder

    return load_decoder(request.param)
