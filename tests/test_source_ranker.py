"""The learned source ranker: its signals, its file, its training on the KB, and the pipeline's use.

The pure parts run on hand-built trees; the training and the pipeline tests use the real KB,
FAISS index and sentence encoder (marked ``encoder``)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from localbt.errors import UsageError
from localbt.generation.source_ranker import (
    DEPTH,
    FEATURES,
    Retrieved,
    SourceRanker,
    features,
    load_ranker,
    parse_ranker,
    shipped_ranker,
)
from localbt.taskspec import parse_task
from localbt.training.holdout import held_out_ids
from localbt.training.ranker import Example, RankerSettings, fit, procedure_verbs, verb_coverage
from localbt.tree import TaskTree, three_layer

REPO = Path(__file__).resolve().parents[1]


def _entry(task: str, phases: list[list[str]], entry_id: str) -> TaskTree:
    return TaskTree(task, three_layer(task, phases), id=entry_id)


DO_LAUNDRY = _entry(
    "Wash the laundry",
    [["Sort the laundry", "Load the washing machine"], ["Start the washing machine"]],
    "wash-the-laundry",
)
FOLD_TOWELS = _entry(
    "Fold towels",
    [["Pick a towel", "Fold the towel in half"], ["Fold the towel again", "Stack the towel"]],
    "fold-towels",
)


def _candidates() -> list[Retrieved]:
    return [
        Retrieved(DO_LAUNDRY, 0.8, (0.85, 0.4, 1.0)),
        Retrieved(FOLD_TOWELS, 0.6, (0.6, 0.5, 0.2)),
    ]


def test_the_signals_of_the_same_activity_on_another_object() -> None:
    rows = features(parse_task("Fold the laundry"), _candidates())
    assert len(rows) == 2 and all(len(r) == len(FEATURES) for r in rows)
    named = [dict(zip(FEATURES, r)) for r in rows]
    assert named[0]["retrieval"] == 0.8 and named[0]["task_cosine"] == 0.85
    assert named[0]["same_verb"] == 0.0 and named[1]["same_verb"] == 1.0  # "fold" / "fold"
    assert named[0]["verb_in_steps"] == 0.0 and named[1]["verb_in_steps"] == 1.0
    assert named[0]["subject_overlap"] == 1.0 and named[1]["subject_overlap"] == 0.0  # laundry
    assert named[0]["subject_in_steps"] == 1.0 and named[1]["subject_in_steps"] == 0.0
    assert named[0]["rank"] == 0.0 and named[1]["rank"] == pytest.approx(-1 / DEPTH)
    # The products: the same verb with the candidate's closeness, zero without the same verb.
    assert named[1]["same_verb_x_task_cosine"] == pytest.approx(0.6)
    assert named[1]["same_verb_x_lexical"] == pytest.approx(0.2)
    assert named[0]["same_verb_x_task_cosine"] == 0.0 and named[0]["same_verb_x_retrieval"] == 0.0
    assert named[1]["verb_in_steps_x_subject_in_steps"] == 0.0  # folds, but towels, not laundry


def _ranker(weights: dict[str, float]) -> SourceRanker:
    n = len(FEATURES)
    return SourceRanker(tuple(weights.get(f, 0.0) for f in FEATURES), (0.0,) * n, (1.0,) * n, {})


def test_order_follows_the_weights_and_ties_keep_retrieval_order() -> None:
    spec = parse_task("Fold the laundry")
    assert _ranker({"same_verb": 1.0}).order(spec, _candidates()) == [1, 0]
    assert _ranker({"retrieval": 1.0}).order(spec, _candidates()) == [0, 1]
    assert _ranker({}).order(spec, _candidates()) == [0, 1]  # all scores equal
    # Retrieval's first (0.8) is kept when it reaches ``sure``, whatever the score says.
    sure = replace(_ranker({"same_verb": 1.0}), sure=0.8)
    assert sure.order(spec, _candidates()) == [0, 1]
    assert replace(sure, sure=0.81).order(spec, _candidates()) == [1, 0]


def test_a_ranker_file_round_trips_and_bad_files_are_one_line_errors(tmp_path: Path) -> None:
    ranker = _ranker({"same_verb": 0.5, "lexical": -0.25})
    path = tmp_path / "r.json"
    path.write_text(ranker.to_json(), encoding="utf-8")
    again = load_ranker(path)
    assert again.weights == ranker.weights and again.to_json() == ranker.to_json()
    data = json.loads(ranker.to_json())
    cases = {
        "not json": "{",
        "other format": json.dumps({**data, "format": "x"}),
        "old features": json.dumps({**data, "feature_version": "source-rank/0"}),
        "short weights": json.dumps({**data, "weights": [1.0]}),
        "zero scale": json.dumps({**data, "scale": [0.0] * len(FEATURES)}),
        "nan": json.dumps({**data, "weights": [float("nan")] * len(FEATURES)}),
        "sure not a number": json.dumps({**data, "sure": "high"}),
    }
    for why, text in cases.items():
        with pytest.raises(UsageError) as err:
            parse_ranker(text, "r.json")
        assert "r.json" in str(err.value) and "\n" not in str(err.value), why
    with pytest.raises(UsageError, match="cannot read"):
        load_ranker(tmp_path / "missing.json")


def test_labels_count_shared_actions_and_the_fit_learns_the_signal_that_predicts_them() -> None:
    assert procedure_verbs(FOLD_TOWELS) == {"pick", "fold", "stack"}
    fold_shirts = _entry("Fold shirts", [["Lay the shirt flat", "Fold the shirt"]], "f")
    # Folding shirts does one of the three things folding towels does; washing does none.
    assert verb_coverage(procedure_verbs(FOLD_TOWELS), procedure_verbs(fold_shirts)) == 1 / 3
    assert verb_coverage(procedure_verbs(fold_shirts), procedure_verbs(FOLD_TOWELS)) == 1 / 2
    assert verb_coverage(procedure_verbs(FOLD_TOWELS), procedure_verbs(DO_LAUNDRY)) == 0.0
    assert verb_coverage(frozenset(), frozenset({"fold"})) == 0.0
    # Synthetic lists where the candidate with same_verb = 1 always has the better label.
    examples = []
    for k in range(20):
        rows = [[0.0] * len(FEATURES) for _ in range(3)]
        good = k % 3
        rows[good][FEATURES.index("same_verb")] = 1.0
        rows[(k // 3) % 3][FEATURES.index("lexical")] = 1.0  # on good and bad ones alike
        labels = tuple(0.9 if i == good else 0.1 for i in range(3))
        examples.append(Example(f"t{k}", ("a", "b", "c"), tuple(map(tuple, rows)), labels))
    weights, mean, scale = fit(examples, RankerSettings(iterations=300))
    assert weights == fit(examples, RankerSettings(iterations=300))[0]  # no randomness
    assert weights[FEATURES.index("same_verb")] > 1.0
    assert abs(weights[FEATURES.index("lexical")]) < weights[FEATURES.index("same_verb")] / 3
    learned = SourceRanker(tuple(weights), tuple(mean), tuple(scale), {})
    assert all(
        learned.scores(e.rows).index(max(learned.scores(e.rows))) == e.labels.index(0.9)
        for e in examples
    )


@pytest.mark.encoder
def test_the_shipped_ranker_is_what_training_on_the_shipped_kb_gives() -> None:
    """Same KB, same file: the shipped ranker is reproducible, was trained without any
    evaluation task's entries, and beats retrieval's first on the cross-validated figure."""
    from localbt.kb.store import load_kb
    from localbt.training.ranker import train_ranker

    trained = json.loads(train_ranker().to_json())
    shipped = json.loads((REPO / "localbt" / "data" / "source-ranker.json").read_text("utf-8"))
    # The sentence encoder's last bits depend on torch's thread count (docs/benchmarks.md), and
    # gradient descent carries them into the 9th decimal: the weights agree to 1e-6, the rest
    # (the ids left out, the KB hash, the settings, the figures to 4 decimals) exactly.
    for name in ("weights", "mean", "scale"):
        assert trained[name] == pytest.approx(shipped[name], abs=1e-6), name
        del trained[name], shipped[name]
    assert trained == shipped
    about = shipped_ranker().about
    assert about["kb_content_hash"] == load_kb(None).content_hash
    assert about["held_out"] == sorted(held_out_ids(list(load_kb(None))))
    figures = about["cross_validated"]
    assert figures["ranker_first"] > figures["retrieval_first"] + 0.01


@pytest.mark.encoder
def test_the_pipeline_adapts_the_ranked_source_only_for_tasks_the_kb_lacks() -> None:
    from localbt.llm.fake import FakeDecoder
    from localbt.pipeline import Pipeline

    def sources(**kw: object) -> list[str]:
        pipe = Pipeline(decoder=FakeDecoder(lambda prompt: ""), **kw)  # type: ignore[arg-type]
        spec = parse_task("Fold the laundry")
        found, _ = pipe._sources(spec, None, frozenset(pipe._kb().entries_of(spec)))
        if kw.get("best_of") == 3:
            assert len(found) == 3
        return [tree.task for tree, _ in found]

    # Held out, retrieval's first is the same object under another activity; the ranker
    # puts a folding or putting-away procedure first.
    assert sources(holdout=True, source_ranking="retrieval")[0] == "Do the laundry"
    learned = sources(holdout=True)
    assert learned[0] != "Do the laundry" and len(learned) == 1  # best-of 1 by default
    assert sources(holdout=True, best_of=3)[0] == learned[0]  # the ranker's order, 3 deep
    # The KB's own procedure of the task is never re-ranked away.
    assert sources() == ["Fold the laundry"]
    # A near-certain retrieval match ("Desktop assembly", 0.91) is not re-ranked away.
    pipe = Pipeline(decoder=FakeDecoder(lambda prompt: ""))
    spec = parse_task("Desktop computer assembly")
    found, _ = pipe._sources(spec, None, frozenset(pipe._kb().entries_of(spec)))
    assert found[0][0].id == "desktop-assembly"
    with pytest.raises(UsageError, match="source ranking"):
        Pipeline(decoder=FakeDecoder(lambda prompt: ""), source_ranking="best")
