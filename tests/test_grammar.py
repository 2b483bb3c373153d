"""The grammar's shape: numbering written by the grammar, bounds, whitelist, token budget.

Acceptance by llama.cpp itself is tested against the real models in test_llama_real.py. Here the
grammars (acyclic by construction) are translated into Python regular expressions, so what a
grammar admits and refuses is checked exactly, without a model.
"""

from __future__ import annotations

import functools
import re

import pytest

from localbt.errors import UsageError
from localbt.generation.grammar import GrammarSpec, build_gbnf, max_chars, max_tokens

_TOKEN = re.compile(r'\s*("(?:[^"\\]|\\.)*"|\[[^\]]*\]|\{\d+,\d+\}|[()|?]|[a-zA-Z0-9_]+)')


@functools.lru_cache(maxsize=16)
def to_regex(gbnf: str) -> re.Pattern[str]:
    """The language of an acyclic GBNF grammar of the subset build_gbnf emits, as a regex."""
    table = rules(gbnf)
    memo: dict[str, str] = {}

    def rule(name: str) -> str:
        if name not in memo:
            memo[name] = "(?:" + body(table[name]) + ")"
        return memo[name]

    def body(text: str) -> str:
        out = []
        pos = 0
        text = text.strip()
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            assert m, f"cannot read {text[pos:]!r}"
            tok = m.group(1)
            pos = m.end()
            if tok.startswith('"'):
                lit = tok[1:-1].replace("\\n", "\n").replace('\\"', '"').replace("\\\\", "\\")
                out.append(re.escape(lit))
            elif tok.startswith("["):
                inner = tok[1:-1]
                if inner.endswith("-"):
                    inner = inner[:-1] + "\\-"
                out.append("[" + inner + "]")
            elif tok.startswith("{"):
                out.append(tok)
            elif tok in "()|?":
                out.append("(?:" if tok == "(" else tok)
            else:
                out.append(rule(tok))
        return "".join(out)

    return re.compile(rule("root"))


def admits(gbnf: str, text: str) -> bool:
    return to_regex(gbnf).fullmatch(text) is not None


def rules(gbnf: str) -> dict[str, str]:
    out = {}
    for line in gbnf.strip().splitlines():
        name, _, body = line.partition(" ::= ")
        out[name] = body
    return out


def test_exact_phase_count_has_no_optional_phase() -> None:
    r = rules(build_gbnf(GrammarSpec(phases=(3, 3), steps=(2, 4))))
    assert r["root"] == "phase1 phase2 phase3"
    assert set(k for k in r if k.startswith("phase")) == {"phase1", "phase2", "phase3"}
    assert r["phase2"] == '"Phase 2.\\n" step1'


def test_phase_range_nests_optionals() -> None:
    r = rules(build_gbnf(GrammarSpec(phases=(2, 4), steps=(1, 3))))
    assert r["root"] == "phase1 phase2 (phase3 (phase4)?)?"


def test_steps_range_end_rules() -> None:
    r = rules(build_gbnf(GrammarSpec(phases=(1, 1), steps=(2, 4))))
    # Step 1 cannot end a phase (min 2 steps); 2 and 3 may; 4 must.
    assert r["step1"] == '"Step 1. " text ";\\n" step2'
    assert r["step2"] == '"Step 2. " text (";\\n" step3 | ".\\n")'
    assert r["step4"] == '"Step 4. " text ".\\n"'
    assert "step5" not in r


def test_free_verb_is_capitalized_word_and_words_bounded() -> None:
    r = rules(build_gbnf(GrammarSpec(phases=(1, 1), steps=(1, 1), max_step_words=5, max_word_chars=10)))
    assert r["verb"] == "[A-Z] [a-z]{1,9}"
    assert r["text"] == "verb free4"
    assert r["free4"] == '(","? " " word){0,4}'
    assert r["word"].endswith("{0,9}")
    # The safe character set keeps the structure's own delimiters out of a word.
    classes = re.sub(r"\{\d+,\d+\}", "", r["word"])
    assert not set(";.,\n\\") & set(classes)


def test_single_word_steps() -> None:
    r = rules(build_gbnf(GrammarSpec(phases=(1, 1), steps=(1, 1), max_step_words=1)))
    assert r["text"] == "verb"
    assert "free" not in " ".join(r)


def test_verb_whitelist_capitalized_and_phrasal() -> None:
    r = rules(build_gbnf(GrammarSpec(phases=(1, 1), steps=(1, 3), verbs=("pick", "pick up", "place"))))
    assert r["verb"] == '"Pick" | "Pick up" | "Place"'


@pytest.mark.parametrize(
    "kwargs",
    [
        {"phases": (0, 2), "steps": (1, 2)},
        {"phases": (3, 2), "steps": (1, 2)},
        {"phases": (1, 2), "steps": (1, 40)},
        {"phases": (1, 2), "steps": (1, 2), "verbs": ()},
        {"phases": (1, 2), "steps": (1, 2), "verbs": ("Pick",)},
        {"phases": (1, 2), "steps": (1, 2), "verbs": ("pick;drop",)},
        {"phases": (1, 2), "steps": (1, 2), "max_step_words": 0},
    ],
)
def test_bad_specs_refused(kwargs: dict) -> None:
    with pytest.raises(UsageError):
        GrammarSpec(**kwargs)


def _longest_answer(spec: GrammarSpec) -> str:
    """The longest text the grammar admits, written out by hand from the spec."""
    verb = max(spec.verbs, key=len).capitalize() if spec.verbs else "V" + "v" * (spec.max_word_chars - 1)
    word = "w" * spec.max_word_chars
    step = ", ".join([verb] + [word] * (spec.max_step_words - 1))
    out = []
    for i in range(1, spec.phases[1] + 1):
        out.append(f"Phase {i}.\n")
        n = spec.steps[1]
        for k in range(1, n + 1):
            out.append(f"Step {k}. {step}{';' if k < n else '.'}\n")
    return "".join(out)


@pytest.mark.parametrize(
    "spec",
    [
        GrammarSpec(phases=(1, 1), steps=(1, 1), max_step_words=1),
        GrammarSpec(phases=(2, 4), steps=(1, 5)),
        GrammarSpec(phases=(10, 12), steps=(12, 12), verbs=("pick up",)),
    ],
)
def test_token_budget_covers_longest_answer(spec: GrammarSpec) -> None:
    longest = _longest_answer(spec)
    # Each token adds >= 1 character, so characters bound tokens.
    assert len(longest) <= max_chars(spec)
    assert max_tokens(spec) > len(longest)
    # The longest answer really has the shape of the rules (numbering, terminators).
    assert re.fullmatch(r"(Phase \d+\.\n(Step \d+\. [^\n;.]+[;.]\n)+)+", longest)


def test_same_spec_same_bytes() -> None:
    a = build_gbnf(GrammarSpec(phases=(2, 3), steps=(1, 4), verbs=("pick", "drop")))
    b = build_gbnf(GrammarSpec(phases=(2, 3), steps=(1, 4), verbs=("pick", "drop")))
    assert a == b and a.endswith("\n")


def test_regex_translation_admits_and_refuses() -> None:
    g = build_gbnf(GrammarSpec(phases=(1, 2), steps=(1, 2), max_step_words=4))
    assert admits(g, "Phase 1.\nStep 1. Pick the cup.\n")
    assert admits(g, "Phase 1.\nStep 1. Pick cups, plates.\n")
    assert not admits(g, "Phase 1.\nStep 1. Pick the cup,.\n")
    assert admits(g, "Phase 1.\nStep 1. Pick the cup;\nStep 2. Place it.\nPhase 2.\nStep 1. Wipe.\n")
    assert not admits(g, "Phase 1.\nStep 1. pick the cup.\n")  # verb not capitalized
    assert not admits(g, "Phase 1.\nStep 2. Pick the cup.\n")  # numbering is fixed
    assert not admits(g, "Phase 1.\nStep 1. Pick the cup\n")  # no terminator
    assert not admits(g, "Phase 1.\nStep 1. Pick the cup;\n")  # ';' cannot end a phase
    assert not admits(g, "Phase 1.\nStep 1. Pick the red cup now.\n")  # 5 words > 4
    assert not admits(g, "Phase 1.\nStep 1. Pick the cup.\nPhase 3.\nStep 1. Wipe.\n")
    assert not admits(g, "Phase 1.\nStep 1. Pick the cup.\nextra")  # ends cleanly


def test_whitelist_admits_only_listed_verbs() -> None:
    g = build_gbnf(GrammarSpec(phases=(1, 1), steps=(1, 3), verbs=("pick up", "place")))
    assert admits(g, "Phase 1.\nStep 1. Pick up the CPU;\nStep 2. Place the CPU in the socket.\n")
    assert not admits(g, "Phase 1.\nStep 1. Install the CPU.\n")
    assert not admits(g, "Phase 1.\nStep 1. Pick the CPU.\n")


def test_longest_answer_is_admitted() -> None:
    spec = GrammarSpec(phases=(1, 2), steps=(1, 3), max_step_words=5, max_word_chars=6)
    assert admits(build_gbnf(spec), _longest_answer(spec))


def test_shape_gives_each_phase_its_own_exact_step_count() -> None:
    """The source's phase lengths (3, 1, 2) exactly: no phase borrows or lends a step."""
    g = build_gbnf(GrammarSpec(phases=(3, 3), steps=(1, 3), max_step_words=3, shape=(3, 1, 2)))
    a, b, c = "Step 1. Cut it;\nStep 2. Wipe it;\nStep 3. Dry it.\n", "Step 1. Wipe.\n", (
        "Step 1. Pick it;\nStep 2. Place it.\n"
    )
    assert admits(g, f"Phase 1.\n{a}Phase 2.\n{b}Phase 3.\n{c}")
    assert not admits(g, f"Phase 1.\n{c}Phase 2.\n{b}Phase 3.\n{a}")  # lengths swapped
    assert not admits(g, f"Phase 1.\n{a}Phase 2.\n{c}Phase 3.\n{c}")
    assert not admits(g, f"Phase 1.\n{a}Phase 2.\n{b}")  # a phase missing
    assert max_tokens(GrammarSpec(phases=(3, 3), steps=(1, 3), shape=(3, 1, 2))) > len(
        _longest_answer(GrammarSpec(phases=(3, 3), steps=(3, 3)))
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        {"phases": (2, 3), "steps": (1, 3), "shape": (3, 1)},  # phase count not exact
        {"phases": (2, 2), "steps": (2, 3), "shape": (3, 1)},  # a count outside the range
        {"phases": (3, 3), "steps": (1, 3), "shape": (3, 1)},  # shape shorter than phases
    ],
)
def test_shapes_that_do_not_fit_are_refused(kwargs: dict) -> None:
    with pytest.raises(UsageError, match="shape"):
        GrammarSpec(**kwargs)


BANNED = GrammarSpec(
    phases=(1, 1), steps=(1, 2), max_step_words=5,
    banned_steps=("Insert screws", "Lift the car", "Fasten screws"),
    banned_words=("conveyor", "wheel"),
)


@pytest.mark.parametrize(
    ("step", "ok"),
    [
        ("Insert screws", False),
        ("Lift the car", False),
        ("Fasten screws", False),
        ("Insert", True),
        ("Insert the screws", True),
        ("Insert screws firmly", True),
        ("Insert screws,", False),  # a comma cannot end a step
        ("Insert, screws", True),  # a comma leaves the banned path
        ("Lift the car door", True),
        ("Lift the", True),
        ("Lift a car", True),
        ("Lifts the car", True),
        ("Move the conveyor", False),
        ("Move the Wheel", False),
        ("Move the wheels", False),
        ("Move the Wheels", False),
        ("Move the wheel's hub", False),
        ("Move the wheelbase", False),  # long banned words ban what starts with them
        ("Move the conveyorbelt", False),
        ("Move the carpet", True),  # ... short ones only themselves
        ("Move the cars", True),  # "car" is not banned here
        ("Move the car-shaped box", False),  # no '-' or "'" inside words at all
        ("Move the conveyors", False),
        ("Move the convey", True),
        ("Place the desktop", True),
    ],
)
def test_banned_steps_and_words(step: str, ok: bool) -> None:
    assert admits(build_gbnf(BANNED), f"Phase 1.\nStep 1. {step}.\n") is ok


def test_ban_ignored_for_steps_the_grammar_cannot_write() -> None:
    spec = GrammarSpec(phases=(1, 1), steps=(1, 1), max_step_words=3, banned_steps=("Put car at a conveyor", "Lift the car."))
    g = build_gbnf(spec)
    assert not admits(g, "Phase 1.\nStep 1. Lift the car.\n")
    assert admits(g, "Phase 1.\nStep 1. Put car at.\n")


BANNED_VERBS = GrammarSpec(
    phases=(1, 1), steps=(1, 2), max_step_words=5, verbs=("pick", "place", "pick up"),
    banned_steps=("Pick the wheel", "Place the wheel on the hub", "Insert screws"),
)


@pytest.mark.parametrize(
    ("step", "ok"),
    [
        ("Pick the wheel", False),
        ("Place the wheel on the hub", False),
        ("Pick the paste", True),
        ("Pick the wheel nut", True),
        ("Place the wheel", True),
        ("Pick up the wheel", True),  # phrasal verbs are not followed through the ban
        ("Insert screws", False),  # not a listed verb at all
        ("Move the wheel", False),
    ],
)
def test_banned_steps_with_a_verb_whitelist(step: str, ok: bool) -> None:
    assert admits(build_gbnf(BANNED_VERBS), f"Phase 1.\nStep 1. {step}.\n") is ok


PHRASED = GrammarSpec(phases=(1, 1), steps=(1, 3), verbs=("pick up", "move", "place"),
                      phrases=("CPU fan", "motherboard"))


@pytest.mark.parametrize(
    ("step", "ok"),
    [
        ("Pick up the CPU fan", True),
        ("Move the CPU fan to the motherboard", True),
        ("Place the CPU fan next to the motherboard", True),
        ("Place the motherboard", True),
        ("Place the RAM on the motherboard", False),  # another part of the task
        ("Place the CPU fan on the motherboard firmly", False),
        ("Place the CPU", False),
        ("Install the CPU fan", False),  # not a whitelisted verb
        ("Place CPU fan", False),
        ("Place the motherboard on the motherboard", False),  # a phrase related to itself
    ],
)
def test_phrases_bind_steps_to_the_parents_nouns(step: str, ok: bool) -> None:
    assert admits(build_gbnf(PHRASED), f"Phase 1.\nStep 1. {step}.\n") is ok


def test_phrase_grammar_budget_covers_its_longest_step() -> None:
    spec = GrammarSpec(phases=(1, 1), steps=(3, 3), verbs=("place",), phrases=("x" * 48, "z" * 48))
    longest = f"Place the {'x' * 48} next to the {'z' * 48}"
    answer = "Phase 1.\n" + "".join(f"Step {k}. {longest}{';' if k < 3 else '.'}\n" for k in (1, 2, 3))
    assert admits(build_gbnf(spec), answer)
    assert len(answer) <= max_chars(spec)


@pytest.mark.parametrize("kwargs", [
    {"phrases": ("CPU-fan",)},
    {"phrases": ("x" * 49,)},
    {"phrases": ("fan",), "banned_steps": ("Pick the fan",)},
])
def test_bad_phrases_refused(kwargs: dict) -> None:
    with pytest.raises(UsageError, match="phrase"):
        GrammarSpec(phases=(1, 1), steps=(1, 1), **kwargs)


def test_paired_verbs_must_relate_two_phrases() -> None:
    spec = GrammarSpec(phases=(1, 1), steps=(1, 1), verbs=("pick", "move"),
                       phrases=("fan", "board"), paired_verbs=("move",))
    g = build_gbnf(spec)
    assert admits(g, "Phase 1.\nStep 1. Move the fan to the board.\n")
    assert not admits(g, "Phase 1.\nStep 1. Move the fan.\n")
    assert admits(g, "Phase 1.\nStep 1. Pick the fan.\n")
    # With one phrase a paired verb has nothing to relate it to.
    one = build_gbnf(GrammarSpec(phases=(1, 1), steps=(1, 1), verbs=("pick", "move"),
                                 phrases=("fan",), paired_verbs=("move",)))
    assert admits(one, "Phase 1.\nStep 1. Pick the fan.\n")
    assert not admits(one, "Phase 1.\nStep 1. Move the fan.\n")
    with pytest.raises(UsageError, match="paired"):
        GrammarSpec(phases=(1, 1), steps=(1, 1), verbs=("move",), phrases=("fan",),
                    paired_verbs=("move",))
    with pytest.raises(UsageError, match="paired"):
        GrammarSpec(phases=(1, 1), steps=(1, 1), paired_verbs=("move",))
