"""A batch with one fuzzed job finishes every other job: ``localbt run`` in-process, the real
pipeline (retrieval by ``--source``, Phase-Step decoding, construction) with the scripted fake
decoder in place of a model (``fuzz_strategies.check_batch_line``, ``check_batch_answer``).
Construction grounds verbs with the sentence encoder, hence the ``encoder`` marker
(``make test-fast`` leaves these out; ``make test`` runs them)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from fuzz_strategies import EXAMPLES, KINDS, frozen_heap
from test_fuzz_inputs import fuzz_test

pytestmark = pytest.mark.encoder

#: A batch is several jobs through the whole pipeline: fewer examples than the other kinds.
BATCHES = max(10, EXAMPLES // 8)


@pytest.fixture(scope="module", autouse=True)
def _encoder_once(encoder: Any) -> Iterator[None]:
    """Load the encoder before the first example, so that no example pays for it (the bound),
    and keep its objects out of the garbage collector's walks while the examples run."""
    with frozen_heap():
        yield


test_fuzz_a_batch_with_one_fuzzed_line_finishes_every_other_job = fuzz_test(
    KINDS["batch-line"], BATCHES
)
test_fuzz_a_batch_with_one_fuzzed_answer_or_task_finishes_every_other_job = fuzz_test(
    KINDS["batch-answer"], BATCHES
)
