"""Model names to files: presets, paths, models/ stems; sha256 checks; one-line ModelErrors."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from localbt import config
from localbt.errors import ModelError
from localbt.llm import presets as models

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture()
def tmp_models(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A models/ folder with the real registry, and a private cache."""
    folder = tmp_path / "models"
    folder.mkdir()
    shutil.copy(REPO / "models" / "presets.json", folder / "presets.json")
    monkeypatch.setenv("LOCALBT_MODELS", str(folder))
    monkeypatch.setenv("LOCALBT_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("LOCALBT_MODEL", raising=False)
    return folder


def test_registry_has_both_presets_with_fields() -> None:
    names = {p.name: p for p in models.presets()}
    assert set(names) >= {"gemma-3-270m", "smollm2-135m"}
    assert names["gemma-3-270m"].prompting == "completion"
    assert names["smollm2-135m"].prompting == "chat"
    for p in names.values():
        assert len(p.sha256) == 64 and p.licence and p.package and p.file
    assert models.default_name() == "gemma-3-270m-kb"  # base plus the shipped adapter


def test_unknown_model_is_one_line(tmp_models: Path) -> None:
    with pytest.raises(ModelError, match="unknown model 'nope'") as info:
        models.resolve("nope")
    assert "\n" not in str(info.value)


def test_missing_path(tmp_models: Path) -> None:
    with pytest.raises(ModelError, match="does not exist"):
        models.resolve(str(tmp_models / "absent.gguf"))


def test_dropped_file_found_by_stem_and_prompting_guessed(tmp_models: Path) -> None:
    (tmp_models / "my-model.gguf").write_bytes(b"GGUF" + b"\0" * 16)
    (tmp_models / "Tiny-Instruct.Q8.gguf").write_bytes(b"GGUF" + b"\0" * 16)
    mine = models.resolve("my-model")
    assert mine.path == (tmp_models / "my-model.gguf").resolve() and mine.prompting == "completion"
    assert models.resolve("Tiny-Instruct.Q8").prompting == "chat"
    assert [p.stem for p in models.user_models()] == ["Tiny-Instruct.Q8", "my-model"]


def test_not_a_gguf_is_refused(tmp_models: Path) -> None:
    bad = tmp_models / "broken.gguf"
    bad.write_bytes(b"this is not a model")
    with pytest.raises(ModelError, match="not a GGUF file"):
        models.load_decoder(str(bad))


def test_truncated_gguf_is_refused_by_llama(tmp_models: Path) -> None:
    bad = tmp_models / "cut.gguf"
    bad.write_bytes(b"GGUF" + b"\x03\x00\x00\x00" + b"\x00" * 8)
    with pytest.raises(ModelError, match="cut.gguf"):
        models.load_decoder(str(bad))


def test_corrupt_assembled_preset_detected_and_prepare_repairs(
    tmp_models: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A chunk-assembled preset (a tiny stand-in package, so no 253 MB copy in a unit test)."""
    import hashlib
    import json

    body = b"GGUF tiny model"
    pkg = tmp_path / "pkgs" / "tiny_chunks"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(
        "from pathlib import Path\n"
        "def verify_chunks():\n    pass\n"
        "def assemble(output_path, overwrite=False):\n"
        f"    Path(output_path).write_bytes({body!r})\n    return Path(output_path)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path / "pkgs"))
    registry = json.loads((tmp_models / "presets.json").read_text())
    registry["models"].append({
        "name": "tiny", "file": "tiny.gguf", "sha256": hashlib.sha256(body).hexdigest(),
        "prompting": "completion", "licence": "test", "package": "tiny-chunks==0",
        "locate": {"kind": "assemble", "module": "tiny_chunks"},
    })
    registry["models"] = [m for m in registry["models"]
                          if "gemma-3-270m" not in (m["name"], m.get("base"))]
    (tmp_models / "presets.json").write_text(json.dumps(registry))
    models._load_registry.cache_clear()
    try:
        model = models.resolve("tiny")  # assembles on first use
        assert model.path == config.cache_dir() / "models" / "tiny.gguf"
        assert models.verify(model) == hashlib.sha256(body).hexdigest()
        model.path.write_bytes(b"GGUF broken")
        with pytest.raises(ModelError, match="tiny: .* is corrupt"):
            models.verify(model)
        done = {m.name: d for m, d in models.prepare()}
        assert done["tiny"] == hashlib.sha256(body).hexdigest()
        assert model.path.read_bytes() == body
    finally:
        models._load_registry.cache_clear()


def test_smollm_file_is_read_from_the_wheel() -> None:
    model = models.resolve("smollm2-135m")
    assert model.path.name == "SmolLM2-135M-Instruct.Q4_1.gguf"
    assert "site-packages" in str(model.path)
    assert models.verify(model) == model.sha256


def test_sha_stamp_remembers_and_notices_change(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("LOCALBT_CACHE", str(tmp_path / "cache"))
    f = tmp_path / "x.bin"
    f.write_bytes(b"one")
    first = models.file_sha256(f)
    assert models.file_sha256(f) == first
    f.write_bytes(b"two!")
    assert models.file_sha256(f) != first


def test_cli_models_path_list_verify(capsys: pytest.CaptureFixture[str]) -> None:
    from localbt.cli import main

    assert main(["models", "path"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert Path(last).is_file() and Path(last).name == "gemma-3-270m-q4_k_m.gguf"
    assert main(["models", "path", "smollm2-135m"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].endswith("SmolLM2-135M-Instruct.Q4_1.gguf")
    assert main(["models", "list"]) == 0
    out = capsys.readouterr().out
    assert "*gemma-3-270m" in out and "smollm2-135m" in out and "chat" in out
    assert main(["models", "path", "nope"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("localbt: error: unknown model 'nope'") and err.count("\n") == 1


def test_a_preset_with_a_base_inherits_it_and_checks_its_adapter(
    tmp_models: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A registry entry that is a preset plus a LoRA adapter: the base's file and fields, its own
    adapter file in the registry's folder, whose sha256 is checked like the model's."""
    import json

    registry = json.loads((tmp_models / "presets.json").read_text())
    adapter = tmp_models / "mine.lora.gguf"
    adapter.write_bytes(b"GGUF adapter stand-in")
    registry["models"] = [m for m in registry["models"] if not m.get("base")]
    registry["models"].append(
        {"name": "mine", "base": "smollm2-135m", "adapter": adapter.name,
         "adapter_sha256": models.sha256_file(adapter), "description": "test"}
    )
    (tmp_models / "presets.json").write_text(json.dumps(registry))
    models._load_registry.cache_clear()
    try:
        mine = models.get_preset("mine")
        base = models.get_preset("smollm2-135m")
        assert mine is not None and base is not None
        assert (mine.file, mine.sha256, mine.prompting) == (base.file, base.sha256, base.prompting)
        found = models.resolve("mine")
        assert found.adapter == adapter and found.path == models.resolve("smollm2-135m").path
        models.verify(found)
        adapter.write_bytes(b"GGUF another adapter")
        with pytest.raises(ModelError, match="adapter .* is corrupt"):
            models.verify(found, fresh=True)
        assert "mine.lora" not in [p.name for p in models.user_models()]
    finally:
        models._load_registry.cache_clear()


def test_a_base_that_is_not_a_preset_is_refused(tmp_models: Path) -> None:
    import json

    registry = json.loads((tmp_models / "presets.json").read_text())
    registry["models"].append({"name": "orphan", "base": "no-such-model", "adapter": "x.lora.gguf"})
    (tmp_models / "presets.json").write_text(json.dumps(registry))
    models._load_registry.cache_clear()
    try:
        with pytest.raises(ModelError, match="names base 'no-such-model'"):
            models.presets()
    finally:
        models._load_registry.cache_clear()
