"""A real training run, small: the packaged GGUF read by transformers, LoRA trained through
``localbt.training.trainer.train``, written as a GGUF adapter, and applied by llama.cpp while
decoding under the Phase-Step grammar. One pair is learned by heart, so that the adapter's
effect on the decoder is visible; a killed run resumes to the same bytes.
"""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from localbt.errors import ModelError
from localbt.generation.fragment import decode_answer
from localbt.generation.prompts import source_phases
from localbt.generation.request import spec_for
from localbt.generation.settings import GenerationSettings
from localbt.kb.store import load_kb
from localbt.llm import presets
from localbt.llm.adapter_file import read_metadata
from localbt.llm.llama import LlamaDecoder
from localbt.taskspec import parse_task
from localbt.training.settings import TrainSettings
from localbt.training.trainer import manifest_path, train

pytestmark = pytest.mark.model

#: Three KB procedures of tasks no evaluation set measures.
ENTRIES = ("wooden-dining-chair-assembly", "wiper-blade-replacement", "clean-the-aquarium-filter")
#: One pair, learned by heart: a high learning rate, 12 passes, the top two layers.
SETTINGS = TrainSettings(
    rank=4,
    alpha=8.0,
    layers=2,
    learning_rate=5e-3,
    warmup_steps=0,
    epochs=12.0,
    accumulation=1,
    max_pairs=1,
    checkpoint_every=4,
)


@pytest.fixture(scope="module")
def tiny_kb(tmp_path_factory: pytest.TempPathFactory) -> Path:
    shipped = load_kb()
    folder = tmp_path_factory.mktemp("kb")
    for entry_id in ENTRIES:
        shutil.copy(shipped.files[entry_id], folder / shipped.files[entry_id].name)
    return folder


@pytest.fixture(scope="module")
def trained(tiny_kb: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("models") / "tiny.lora.gguf"
    result = train(
        out,
        kb_dir=tiny_kb,
        settings=SETTINGS,
        holdout=False,
        work_dir=tmp_path_factory.mktemp("work"),
    )
    return result


def test_adapter_and_manifest_say_what_they_were_made_from(trained, tiny_kb: Path) -> None:  # type: ignore[no-untyped-def]
    base = presets.resolve("gemma-3-270m")
    meta = read_metadata(trained.adapter)
    assert meta["base_model"] == "gemma-3-270m" and meta["base_sha256"] == base.sha256
    assert meta["kb_content_hash"] == load_kb(tiny_kb).content_hash
    assert meta["settings"]["rank"] == 4 and meta["alpha"] == 8.0
    assert meta["tensors"] == 2 * 7 * 2  # top 2 layers x 7 projections x (lora_a, lora_b)
    manifest = json.loads(manifest_path(trained.adapter).read_text())
    assert manifest["adapter"]["sha256"] == presets.sha256_file(trained.adapter)
    assert manifest["base_model"]["sha256"] == base.sha256
    assert manifest["pairs"]["used"] == 3 and manifest["steps"] == 12
    assert trained.losses[-1] < trained.losses[0] / 4  # it did learn the pair


def _trained_pair(trained, tiny_kb: Path):  # type: ignore[no-untyped-def]
    manifest = json.loads(manifest_path(trained.adapter).read_text())
    kb = load_kb(tiny_kb)
    ((pair_target, pair_source),) = [tuple(p) for p in manifest["pairs"]["trained_on"]]
    return kb.get(pair_target), kb.get(pair_source), manifest


def test_llama_computes_what_was_trained(trained, tiny_kb: Path) -> None:  # type: ignore[no-untyped-def]
    """llama.cpp on the Q4_K_M base with the GGUF adapter gives the learned answer the same
    probability as transformers with the trained LoRA (measured 2026-12-24 on the shipped
    adapter: -1.398 and -1.398 nats per token; base alone -1.673 and -1.676), and far more than
    the base model alone: the adapter file's tensor names, shapes and scale are right."""
    from localbt.training.base import LlamaTokenizer, load_trainable
    from localbt.training.pairs import training_pair
    from localbt.training.verify import (
        llama_answer_logprob,
        load_adapter_into,
        transformers_answer_logprob,
    )

    target, source, _ = _trained_pair(trained, tiny_kb)
    base = presets.resolve("gemma-3-270m")
    text = training_pair(target, source)
    assert text is not None
    tokenizer = LlamaTokenizer(base.path)
    pair = tokenizer.pair(text.prompt, text.answer)
    tokenizer.close()
    tuned = llama_answer_logprob(base.path, trained.adapter, pair)
    plain = llama_answer_logprob(base.path, None, pair)
    net = load_adapter_into(load_trainable(base.path, threads=2), trained.adapter)
    reference = transformers_answer_logprob(net, pair)
    assert abs(tuned - reference) < 0.1, (tuned, reference)
    assert tuned > plain + 0.5, (tuned, plain)


def test_llama_applies_the_adapter_under_the_grammar(trained, tiny_kb: Path) -> None:  # type: ignore[no-untyped-def]
    """Decoding under the Phase-Step grammar (with the learned answer's shape) with the adapter
    writes another answer than the base model alone, closer to the learned one."""
    target, source, _ = _trained_pair(trained, tiny_kb)
    settings = GenerationSettings(
        frequency_penalty=0.0, refuse_repeats=False, refuse_source_subject=False, balanced=False
    )
    wanted = [[s.rstrip(".") for s in phase] for phase in source_phases(target.root)]
    shape = [len(p) for p in wanted]
    spec = replace(
        spec_for(parse_task(target.task), target, settings), steps=(min(shape), max(shape))
    )
    base = presets.resolve("gemma-3-270m")
    tuned = LlamaDecoder(base.path, model_id="tiny", adapter=trained.adapter)
    plain = presets.load_decoder("gemma-3-270m")
    got = decode_answer(tuned, source, target.task, spec, settings=settings).phases
    untrained = decode_answer(plain, source, target.task, spec, settings=settings).phases
    tuned.close()

    def words(phases: list[list[str]]) -> set[str]:
        return {w for p in phases for s in p for w in re.findall(r"[a-z]{4,}", s.lower())}

    learned = words(wanted)
    assert got != untrained
    assert len(learned & words(got)) > len(learned & words(untrained)), (got, untrained, wanted)


def test_a_killed_run_resumes_to_the_same_bytes(trained, tiny_kb: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "again.lora.gguf"
    work = tmp_path / "work"
    with pytest.raises(ModelError, match="stopped after step 5"):
        train(out, kb_dir=tiny_kb, settings=SETTINGS, holdout=False, work_dir=work, stop_after=5)
    assert not out.exists() and (work / "checkpoint.pt").is_file()
    resumed = train(out, kb_dir=tiny_kb, settings=SETTINGS, holdout=False, work_dir=work)
    assert resumed.resumed_from == 5
    assert out.read_bytes() == trained.adapter.read_bytes()


def test_an_adapter_in_models_answers_to_its_name(
    trained, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    folder = tmp_path / "models"
    folder.mkdir()
    shutil.copy(presets.registry_path(), folder / "presets.json")
    shutil.copy(trained.adapter, folder / "mine.lora.gguf")
    monkeypatch.setenv("LOCALBT_MODELS", str(folder))
    found = presets.resolve("mine")
    assert found.adapter == (folder / "mine.lora.gguf").resolve()
    assert found.path == presets.resolve("gemma-3-270m").path
    decoder = presets.load_decoder("mine")
    assert decoder.adapter == found.adapter and decoder.model_id == "mine"
