"""Grounding: reading steps (rules, no model) and the primitive test (real encoder)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from localbt.config import DEFAULT_VERBS
from localbt.construction.capabilities import (
    DEFAULT_ENCODING,
    DEFAULT_THRESHOLD,
    RobotProfile,
    default_profile,
    load_profile,
    parse_verbs,
)
from localbt.construction.grounding import angular_similarity, ground_step, labeled_verbs, lemma
from localbt.errors import FormatError, UsageError
from localbt.evaluation.calibration import best_threshold, calibrate, folds, score

DATA = Path(__file__).parent / "data" / "ground_steps.tsv"
HELDOUT = Path(__file__).parent / "data" / "ground_steps_heldout.tsv"


def _rows(path: Path = DATA) -> list[tuple[str, str, str, str]]:
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#") or line.startswith("step\t") or not line.strip():
            continue
        step, verb, obj, extra = line.split("\t")
        rows.append((step, verb, "" if obj == "-" else obj, "" if extra == "-" else extra))
    return rows


@pytest.mark.parametrize(("step", "verb", "obj", "extra"), _rows() + _rows(HELDOUT))
def test_labeled_steps_read_into_verb_object_extra(step: str, verb: str, obj: str, extra: str) -> None:
    g = ground_step(step)
    assert (g.verb, g.object, g.extra or "") == (verb, obj, extra)


def test_labeled_step_set_is_big_enough() -> None:
    rows = _rows()
    assert len(rows) >= 60
    assert sum(bool(r[3]) for r in rows) >= 15  # with extra specification
    assert sum(" " in r[1] for r in rows) >= 8  # phrasal verbs


def test_paper_examples_and_complement() -> None:
    g = ground_step("Move robot arm to desired location")
    assert (g.verb, g.object, g.extra) == ("move", "robot arm", "to desired location")
    g = ground_step("Place the desktop on a flat surface")
    assert g.extra is None and g.complement == "on a flat surface"
    assert ground_step("Step 3. Insert screws;").verb == "insert"
    assert ground_step("Put the box down on the shelf").head == "put"


def test_phrasal_verbs_only_with_their_particles() -> None:
    assert ground_step("Plug in the cable").verb == "plug in"
    assert ground_step("Place in the box").verb == "place"  # "in" opens a place here
    assert ground_step("Pick the cup up").verb == "pick up"


def test_lemma_reads_inflected_verbs() -> None:
    assert [lemma(w) for w in ("Places", "picking", "Carries", "Pushed", "stopping")] == [
        "place",
        "pick",
        "carry",
        "push",
        "stop",
    ]
    assert ground_step("The robot picks the cup").verb == "pick"


def test_empty_step_is_refused() -> None:
    with pytest.raises(UsageError, match="no words"):
        ground_step("  ;  ")


def test_angular_similarity_matches_the_paper_formula() -> None:
    assert angular_similarity(1.0) == pytest.approx(1.0)
    assert angular_similarity(0.0) == pytest.approx(0.0)
    assert angular_similarity(-1.0) == pytest.approx(-1.0)
    assert angular_similarity(0.5) == pytest.approx(1 - 2 * (1 / 3))  # arccos(.5) = pi/3


# --- the capability profile -------------------------------------------------------------------


def test_parse_verbs() -> None:
    assert parse_verbs(" pick, Drop ,pick up") == ("pick", "drop", "pick up")
    for bad in ("", "pick,,drop", "pick,pick", "Pick!"):
        with pytest.raises(UsageError):
            parse_verbs(bad)


def test_load_profile_yaml_and_json(tmp_path: Path) -> None:
    y = tmp_path / "arm.yaml"
    y.write_text("name: arm\nverbs: [pick, place]\nthreshold: 0.4\n", encoding="utf-8")
    assert load_profile(y) == RobotProfile("arm", ("pick", "place"), 0.4, DEFAULT_ENCODING)
    j = tmp_path / "cart.json"
    j.write_text(json.dumps({"verbs": "move, push"}), encoding="utf-8")
    p = load_profile(j)
    assert (p.name, p.verbs, p.threshold) == ("cart", ("move", "push"), DEFAULT_THRESHOLD)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("verbs: pick\nspeed: 3\n", "unknown field"),
        ("verbs: [1, 2]\n", "'verbs'"),
        ("verbs: [pick]\nthreshold: high\n", "'threshold'"),
        ("verbs: []\n", "empty verb list"),
        ("verbs: [pick]\nencoding: nope\n", "encoding"),
        ("- pick\n", "mapping"),
        ("verbs: [pick\n", "invalid YAML"),
    ],
)
def test_bad_profiles_name_file_and_field(tmp_path: Path, text: str, needle: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(FormatError) as err:
        load_profile(f)
    assert str(f) in str(err.value) and needle in str(err.value)


def test_missing_profile_file(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="cannot read robot profile"):
        load_profile(tmp_path / "none.yaml")


# --- calibration (pure parts) -----------------------------------------------------------------


def test_score_and_threshold_search() -> None:
    s = score([True, True, False, False], [True, False, True, False])
    assert (s.tp, s.fp, s.fn, s.tn, s.precision, s.recall) == (1, 1, 1, 1, 0.5, 0.5)
    t = best_threshold([0.9, 0.8, 0.3, 0.2], [True, True, False, False])
    assert 0.3 < t < 0.8
    assert folds([True, False, True, True, False], 2) == [0, 0, 1, 0, 1]


def test_labeled_verbs_file() -> None:
    rows = labeled_verbs()
    verbs = [v for v, _ in rows]
    assert len(rows) >= 150 and len(set(verbs)) == len(verbs)
    assert 50 <= sum(g for _, g in rows) <= len(rows) - 50
    assert all(v in verbs for v in DEFAULT_VERBS)


# --- the primitive test with the real encoder --------------------------------------------------


@pytest.mark.encoder
def test_primitive_test_with_the_encoder(encoder) -> None:  # type: ignore[no-untyped-def]
    from localbt.construction.grounding import best_match, is_primitive, prime

    profile = default_profile()
    prime(["grab", "install", "wash", "program", "pour"], profile)
    assert best_match("pick up", profile) == ("pick", 1.0)
    assert is_primitive("grab", profile)[0]
    for verb in ("install", "wash", "program", "pour"):
        ok, sim = is_primitive(verb, profile)
        assert not ok and sim < profile.threshold, verb
    strict = RobotProfile("strict", DEFAULT_VERBS, 0.99, DEFAULT_ENCODING)
    assert not is_primitive("grab", strict)[0]  # the threshold is honoured


@pytest.mark.encoder
def test_shipped_threshold_is_the_calibrated_one(encoder) -> None:  # type: ignore[no-untyped-def]
    rows = labeled_verbs()
    shipped = calibrate(rows, DEFAULT_ENCODING)
    assert shipped.threshold == pytest.approx(DEFAULT_THRESHOLD, abs=1e-4)
    assert shipped.cv.f1 >= 0.75 and shipped.cv.precision >= 0.7 and shipped.cv.recall >= 0.7
    assert shipped.paper.f1 < shipped.cv.f1  # the paper's 0.5 does not carry over to MiniLM
