"""Training pairs: the pipeline's own prompt, grammar-writable answers, evaluation tasks held out."""

from __future__ import annotations

import re

import pytest

from localbt.errors import UsageError
from localbt.generation.prompts import phase_step_prompt, render_phases
from localbt.generation.settings import GenerationSettings
from localbt.kb.store import load_kb
from localbt.taskspec import task_key_of
from localbt.training.holdout import evaluation_tasks, extra_exclusions, held_out_ids
from localbt.training.pairs import build_pairs, grammar_answer, grammar_step, learned_order
from localbt.training.settings import TrainSettings
from localbt.training.trainer import pair_order
from localbt.tree import TaskTree, three_layer

#: The Phase-Step grammar's free step text (``localbt.generation.grammar``), as a regex.
GRAMMAR_STEP = re.compile(r"^[A-Z][a-z]{1,15}(,? [A-Za-z0-9]{1,16}){0,11}$")


def entry(entry_id: str, task: str, phases: list[list[str]]) -> TaskTree:
    return TaskTree(task=task, root=three_layer(task, phases), id=entry_id, domain="test")


@pytest.mark.parametrize(
    ("step", "written"),
    [
        ("Lift the car.", "Lift the car"),
        ("Put on the T-shirt;", "Put on the T shirt"),
        ("Brush the dog's fur", "Brush the dogs fur"),
        ("Gather cups, plates and bowls", "Gather cups, plates and bowls"),
        ("Cut the 1/2 inch dowel", "Cut the 1 2 inch dowel"),
        ("place the box", None),  # the grammar's first word is a capitalized verb
        ("Put " + "very " * 11 + "far", None),  # 13 words: over max_step_words
        ("Attach the electroluminescence panel", None),  # a word over 16 characters
        ("", None),
    ],
)
def test_grammar_step(step: str, written: str | None) -> None:
    got = grammar_step(step, GenerationSettings())
    assert got == written
    if got is not None:
        assert GRAMMAR_STEP.match(got)


def test_every_answer_of_the_shipped_kb_is_grammar_text() -> None:
    settings = GenerationSettings()
    kb = load_kb()
    written = 0
    for tree in kb:
        answer = grammar_answer(tree, settings)
        if answer is None:
            continue
        written += 1
        for line in answer.splitlines():
            if line.startswith("Step "):
                body = re.sub(r"^Step \d+\. ", "", line)[:-1]
                assert GRAMMAR_STEP.match(body), (tree.id, line)
            else:
                assert re.fullmatch(r"Phase \d+\.", line), (tree.id, line)
    assert written >= 0.9 * len(kb)  # the pairs lose at most a tenth of the KB to the grammar


def test_pairs_use_the_pipelines_prompt_and_skip_same_task_and_held_out() -> None:
    a = entry("desk-a", "Assemble a desk", [["Lay out the desk parts", "Attach the legs"]])
    same = entry("desk-b", "Desk assembly", [["Unpack the desk", "Screw the top on"]])
    chair = entry("chair", "Assemble a chair", [["Attach the seat", "Attach the back"]])
    held = entry("tea", "Make a cup of tea", [["Boil the water", "Steep the tea"]])
    entries = [a, same, chair, held]
    ranked = {
        "desk-a": [("desk-b", 0.9), ("tea", 0.7), ("chair", 0.6)],
        "chair": [("desk-a", 0.6)],
        "tea": [("chair", 0.5)],
    }
    got = build_pairs(entries, ranked, held_out={"tea": "Make a cup of tea"}, sources_per_entry=1)
    by_target = {p.target: p for p in got.pairs}
    assert set(by_target) == {"desk-a", "chair"}  # desk-b has no ranking; tea is held out
    first = by_target["desk-a"]
    assert first.source == "chair"  # not its own other phrasing, not the held-out tea
    assert first.prompt == phase_step_prompt(chair, "Assemble a desk")
    assert first.answer == render_phases([["Lay out the desk parts", "Attach the legs"]])
    assert got.digest() == build_pairs(entries, ranked, held_out={"tea": ""}).digest()


def test_source_below_skips_the_close_neighbours_for_the_first_far_one() -> None:
    """The adapter decodes only sources below ``adapter_below``; ``source_below`` trains it on
    such sources: a close neighbour gives way to the first far one, and an entry with none
    gives no pair."""
    desk = entry("desk", "Assemble a desk", [["Lay out the desk parts", "Attach the legs"]])
    table = entry("table", "Assemble a table", [["Attach the legs", "Turn the table over"]])
    chair = entry("chair", "Assemble a chair", [["Attach the seat", "Attach the back"]])
    ranked = {
        "desk": [("table", 0.8), ("chair", 0.6)],
        "table": [("desk", 0.8)],
        "chair": [("desk", 0.649), ("table", 0.65)],
    }
    near = {
        p.target: p.source for p in build_pairs([desk, table, chair], ranked, held_out={}).pairs
    }
    assert near == {"desk": "table", "table": "desk", "chair": "desk"}
    far = build_pairs([desk, table, chair], ranked, held_out={}, source_below=0.65).pairs
    assert {p.target: p.source for p in far} == {"desk": "chair", "chair": "desk"}
    assert TrainSettings(source_below=0.65).source_below == 0.65
    with pytest.raises(UsageError, match="source_below"):
        TrainSettings(source_below=0.0)


class _ReverseRanker:
    """A source ranker that puts the candidates it is shown in reverse order."""

    def order(self, spec: object, candidates: list[object]) -> list[int]:
        return list(reversed(range(len(candidates))))


class _FlatViews:
    """A retriever whose per-view scores say nothing (the fake ranker ignores them)."""

    def view_scores(self, query: str, entry_ids: list[str]) -> list[tuple[float, float, float]]:
        return [(0.0, 0.0, 0.0) for _ in entry_ids]


def test_learned_order_ranks_what_the_pipeline_would_offer() -> None:
    """``source_order="learned"``: the entry's own task's other entries and held-out ones are
    left out before the ranker sees the list (the pipeline's holdout never offers them), and
    the pair's source is the ranker's first."""
    desk = entry("desk", "Assemble a desk", [["Lay out the desk parts", "Attach the legs"]])
    desk2 = entry("desk2", "Desk assembly", [["Attach the legs"]])
    table = entry("table", "Assemble a table", [["Attach the legs", "Turn the table over"]])
    chair = entry("chair", "Assemble a chair", [["Attach the seat", "Attach the back"]])
    stool = entry("stool", "Assemble a stool", [["Attach the seat"]])
    entries = [desk, desk2, table, chair, stool]
    ranked = {"desk": [("table", 0.8), ("desk2", 0.7), ("stool", 0.6), ("chair", 0.5)]}
    held = {"stool": "Assemble a stool"}
    got = learned_order(entries, ranked, _FlatViews(), held_out=held, ranker=_ReverseRanker())
    assert got == {"desk": [("chair", 0.5), ("table", 0.8)]}
    pairs = build_pairs(entries, got, held_out=held).pairs
    assert [(p.target, p.source) for p in pairs] == [("desk", "chair")]
    assert TrainSettings(source_order="learned").source_order == "learned"
    with pytest.raises(UsageError, match="source_order"):
        TrainSettings(source_order="random")


def test_held_out_ids_fold_phrasings_and_add_the_listed_ones() -> None:
    entries = [
        entry("a", "Assemble a desktop", [["Open the case"]]),
        entry("b", "Desktop assembly", [["Open the case"]]),
        entry("c", "Assemble a nightstand", [["Attach the legs"]]),
    ]
    assert held_out_ids(entries, ["Desktop assembly"]) == {
        "a": "Desktop assembly",
        "b": "Desktop assembly",
    }


def test_no_evaluation_task_is_a_target_or_source_of_the_shipped_pairs() -> None:
    """The held-out adapter's data: build the pairs of the shipped KB (every entry ranked
    against every other, so any entry could be a source) and look for evaluation tasks."""
    kb = load_kb()
    entries = list(kb)
    held = held_out_ids(entries)
    assert set(extra_exclusions()) <= set(kb.ids)  # the hand-made list names real entries
    tasks = evaluation_tasks()
    assert len(tasks) >= 90
    keys = {task_key_of(e.task): [] for e in entries}
    for e in entries:
        keys[task_key_of(e.task)].append(e.id)
    for task in tasks:
        assert task_key_of(task) is not None, task
        assert set(keys.get(task_key_of(task), ())) <= set(held), task
    ids = kb.ids
    ranked = {
        i: [(j, 0.5) for j in ids[(n + 1) % len(ids) :] + ids[: (n + 1) % len(ids)]]
        for n, i in enumerate(ids)
    }
    pairs = build_pairs(entries, ranked, held_out=held).pairs
    used = {p.target for p in pairs} | {p.source for p in pairs}
    assert not used & set(held)


def test_pair_order_is_seeded_and_covers_every_pair_per_epoch() -> None:
    s = TrainSettings(seed=3, epochs=2.0)
    order = pair_order(10, s)
    assert order == pair_order(10, s) and len(order) == 20
    assert sorted(order[:10]) == list(range(10)) and order[:10] != order[10:]
    assert pair_order(10, TrainSettings(seed=3, epochs=0.5)) == order[:5]
    assert len(pair_order(10, TrainSettings(max_pairs=4))) == 4


def test_the_shipped_adapter_never_saw_an_evaluation_task() -> None:
    """The adapter in models/ names what it was trained on: the shipped KB, with exactly the
    held-out entries of ``held_out_ids``, and none of them among its (target, source) pairs."""
    import json

    from localbt import config
    from localbt.llm import presets
    from localbt.llm.adapter_file import read_metadata

    preset = presets.get_preset("gemma-3-270m-kb")
    assert preset is not None and preset.base == "gemma-3-270m"
    folder = config.shipped_dir(config.PRESETS_PACKAGE, "models")
    adapter = folder / preset.adapter
    assert presets.sha256_file(adapter) == preset.adapter_sha256
    meta = read_metadata(adapter)
    kb = load_kb()
    held = held_out_ids(list(kb))
    assert meta["kb_content_hash"] == kb.content_hash
    assert meta["base_sha256"] == presets.get_preset("gemma-3-270m").sha256
    assert meta["held_out"] == sorted(held)
    manifest = json.loads(adapter.with_suffix(".json").read_text(encoding="utf-8"))
    assert manifest["adapter"]["sha256"] == preset.adapter_sha256
    trained = {i for pair in manifest["pairs"]["trained_on"] for i in pair}
    assert trained and not trained & set(held)


def test_settings_read_back_from_an_adapters_metadata() -> None:
    """``from_dict`` undoes ``as_dict`` (the adapter check rebuilds its LoRA from the metadata),
    and metadata written before a setting existed reads with that setting's default."""
    s = TrainSettings(rank=4, layers=2, modules=("q_proj", "v_proj"), precision="float32")
    assert TrainSettings.from_dict(s.as_dict()) == s
    older = {k: v for k, v in s.as_dict().items() if k != "precision"}
    assert TrainSettings.from_dict(older).precision == TrainSettings().precision


def test_training_takes_the_plain_model_under_the_default_preset() -> None:
    """The default preset carries the shipped adapter; a new adapter trains on the model under
    it (replacing, not stacking), and a plain model is its own."""
    from localbt.llm import presets
    from localbt.training.trainer import plain_model

    default = presets.resolve(None)
    assert default.adapter is not None
    under = plain_model(default)
    assert under.name == "gemma-3-270m" and under.adapter is None
    assert under.path == default.path and plain_model(under) is under
