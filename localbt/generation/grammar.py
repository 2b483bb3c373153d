"""GBNF grammars that force the Phase-Step answer form, built per request.

The grammar, not the model, writes the numbering ("Phase 2.", "Step 3."), so the answer always
reads back into a 3-layer tree. What the model chooses is bounded: how many phases (exactly N, or
a range), how many steps per phase (a range), and each step's words: a capitalized verb first
(optionally from a whitelist), then at most ``max_step_words - 1`` plain words from a safe
character set, or, for expansions, only the given noun phrases ("Pick the fan", "Move the fan to
the motherboard"). ``;`` separates steps inside a phase and ``.`` ends a phase, as in the paper.

Shape of the text a grammar admits (one phase, two steps)::

    Phase 1.
    Step 1. Pick the cup;
    Step 2. Place the cup on the tray.

The answer ends after the last phase's final ``.\\n``; nothing may follow, so llama.cpp stops
there by itself. ``max_tokens(spec)`` is an upper bound on the tokens of the longest admitted
answer (every token adds at least one character), so a decode given that budget cannot be cut
mid-structure.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from localbt.errors import UsageError
from localbt.text import is_verb_name

#: Hard limits that keep a grammar (and its token bound) small enough for a tiny context.
MAX_PHASES = 12
MAX_STEPS = 12
MAX_WORDS = 32
#: Longest noun phrase a phrase-bound grammar takes ("CPU fan", "cup of tea").
MAX_PHRASE_CHARS = 48
#: How a phrase-bound step may relate its two phrases ("Move the fan to the motherboard").
PHRASE_PREPOSITIONS: tuple[str, ...] = (
    "to", "on", "onto", "in", "into", "from", "with", "under", "over", "off", "next to",
)
_PHRASE_RE = re.compile(r"^[A-Za-z0-9]+(?: [A-Za-z0-9]+)*$")


@dataclass(frozen=True)
class GrammarSpec:
    """The bounds of one answer. Ranges are inclusive ``(low, high)``."""

    phases: tuple[int, int]
    steps: tuple[int, int]
    verbs: tuple[str, ...] | None = None
    max_step_words: int = 12
    max_word_chars: int = 16
    #: Step texts the answer may not repeat word for word (e.g. the source's steps).
    banned_steps: tuple[str, ...] = ()
    #: Words no step may use after its verb (matched as written, lower- and capitalized).
    banned_words: tuple[str, ...] = ()
    #: When given, every step speaks only of these noun phrases: "Verb the P" or "Verb the P
    #: prep the Q" (P, Q from the list, prep from ``PHRASE_PREPOSITIONS``). Expansions use it so
    #: that a step's sub-steps handle the step's own object, target and tool and nothing else.
    phrases: tuple[str, ...] = ()
    #: Verbs of the whitelist that, with ``phrases``, must relate two of them ("Move the fan to
    #: the motherboard"): the robot's skill of the verb needs an object and a target.
    paired_verbs: tuple[str, ...] = ()
    #: When given, phase i has exactly ``shape[i - 1]`` steps (``phases`` is then exactly
    #: ``len(shape)``, and ``steps`` must hold every count): the source's own phase lengths.
    shape: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        for label, (lo, hi), limit in (
            ("phases", self.phases, MAX_PHASES),
            ("steps", self.steps, MAX_STEPS),
        ):
            if not (1 <= lo <= hi <= limit):
                raise UsageError(f"grammar {label} range {lo}..{hi} must lie within 1..{limit}")
        if not (1 <= self.max_step_words <= MAX_WORDS):
            raise UsageError(f"max_step_words {self.max_step_words} must lie within 1..{MAX_WORDS}")
        if not (2 <= self.max_word_chars <= 40):
            raise UsageError(f"max_word_chars {self.max_word_chars} must lie within 2..40")
        for phrase in self.phrases:
            if not _PHRASE_RE.match(phrase) or len(phrase) > MAX_PHRASE_CHARS:
                raise UsageError(
                    f"grammar phrase {phrase!r} must be plain words (letters and digits) of at "
                    f"most {MAX_PHRASE_CHARS} characters"
                )
        if self.shape and (
            self.phases != (len(self.shape), len(self.shape))
            or not all(self.steps[0] <= n <= self.steps[1] for n in self.shape)
        ):
            raise UsageError(
                f"grammar shape {list(self.shape)} does not fit phases {self.phases} and steps "
                f"{self.steps}"
            )
        if self.phrases and (self.banned_steps or self.banned_words):
            raise UsageError("grammar phrases cannot be combined with banned steps or words")
        if self.paired_verbs and (not self.phrases or self.verbs is None
                                  or not set(self.paired_verbs) <= set(self.verbs)):
            raise UsageError("grammar paired verbs must be verbs of the whitelist, with phrases")
        if (self.paired_verbs and len(set(self.phrases)) == 1
                and set(self.verbs or ()) <= set(self.paired_verbs)):
            raise UsageError("grammar with one phrase and only paired verbs admits no step")
        if self.verbs is not None:
            if not self.verbs:
                raise UsageError("verb whitelist is empty")
            for verb in self.verbs:
                if not is_verb_name(verb):
                    raise UsageError(
                        f"verb {verb!r} in the whitelist must be lowercase words (e.g. 'pick up')"
                    )

    @classmethod
    def exact(cls, phases: int, steps: tuple[int, int], **kw: object) -> GrammarSpec:
        return cls(phases=(phases, phases), steps=steps, **kw)  # type: ignore[arg-type]


def _lit(text: str) -> str:
    """A GBNF string literal."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def capitalized(verb: str) -> str:
    return verb[:1].upper() + verb[1:]


def _step_chain(name: str, lo: int, hi: int) -> list[str]:
    """Rules ``{name}1`` .. ``{name}{hi}``: "Step K. " text, then ";\n" and the next step, or
    ".\n" once K may end the phase (K >= ``lo``); the last step must end it."""
    out = []
    for k in range(1, hi + 1):
        head = f"{_lit(f'Step {k}. ')} text"
        more = f"{_lit(';' + chr(10))} {name}{k + 1}"
        end = _lit("." + chr(10))
        if k < lo:
            out.append(f"{name}{k} ::= {head} {more}")
        elif k < hi:
            out.append(f"{name}{k} ::= {head} ({more} | {end})")
        else:
            out.append(f"{name}{k} ::= {head} {end}")
    return out


def build_gbnf(spec: GrammarSpec) -> str:
    """The GBNF text for ``spec``; the same spec always gives the same bytes."""
    p_lo, p_hi = spec.phases
    s_lo, s_hi = spec.steps
    rules: list[str] = []

    # root: phases 1..p_lo required, then nested optionals up to p_hi.
    tail = ""
    for i in range(p_hi, p_lo, -1):
        tail = f"(phase{i}{(' ' + tail) if tail else ''})?"
    required = " ".join(f"phase{i}" for i in range(1, p_lo + 1))
    rules.append(f"root ::= {required}{(' ' + tail) if tail else ''}")
    if spec.shape:
        # Phase i's own exact step count: one chain of rules per count the shape uses.
        chains = {count: f"exact{count}step" for count in sorted(set(spec.shape))}
        for i, count in enumerate(spec.shape, start=1):
            rules.append(f"phase{i} ::= {_lit(f'Phase {i}.' + chr(10))} {chains[count]}1")
        for count, name in chains.items():
            rules.extend(_step_chain(name, count, count))
    else:
        for i in range(1, p_hi + 1):
            rules.append(f"phase{i} ::= {_lit(f'Phase {i}.' + chr(10))} step1")
        rules.extend(_step_chain("step", s_lo, s_hi))
    rules.extend(_text_rules(spec))
    return "\n".join(rules) + "\n"


_CH_FIRST = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
#: Letters and digits only: with "-" or "'" inside words a model kept from "wheel" writes
#: "wheel-shaped" or "wheel's"; a plain word is also what grounding and BT ids want.
_CH_REST = _CH_FIRST
_WORD_RE = re.compile(r"^[a-zA-Z0-9]+$")
#: A banned word this long also bans every word that starts with it ("conveyorbelt").
PREFIX_BAN_MIN = 5
#: Between two words of a step: a space, or a comma and a space.
SEP = '","? " "'


def _char_class(chars: str) -> str:
    """A GBNF character class listing ``chars``; '-' goes last, where it is literal."""
    body = "".join(c for c in chars if c != "-") + ("-" if "-" in chars else "")
    return f"[{body}]"


#: The first word of a free-text step: a capitalized verb (``_verb_rule`` without a whitelist).
_VERB_WORD_RE = re.compile(r"^[A-Z][a-z]+$")


def writable_step(step: str, max_step_words: int, max_word_chars: int) -> str | None:
    """``step`` if the free-text step grammar (no whitelist, no bans) can write it as it is,
    else None: a capitalized verb, then plain words joined by a space or ", ", at most
    ``max_step_words`` words of at most ``max_word_chars`` characters. What a model trained on
    Phase-Step answers may be taught to write (``localbt.training.pairs``)."""
    words = step.split(" ")
    if not words or len(words) > max_step_words or words[-1].endswith(","):
        return None
    cores = [w[:-1] if w.endswith(",") else w for w in words]
    if not _VERB_WORD_RE.match(cores[0]):
        return None
    if not all(_WORD_RE.match(c) and len(c) <= max_word_chars for c in cores):
        return None
    return step


def _words_of(step: str) -> list[str] | None:
    """A step as the grammar's words, or None when the grammar could not produce it anyway."""
    words = step.strip().rstrip(";.").replace(",", " ").split()
    if not words or not all(_WORD_RE.match(w) for w in words):
        return None
    return words


class _Rules:
    """Collects generated rules for the text part, with "a word not in S" rules memoized."""

    def __init__(self, spec: GrammarSpec) -> None:
        self.spec = spec
        self.L = spec.max_word_chars
        self.out: list[str] = []
        self._except: dict[frozenset[str], str] = {}
        self._tails: set[int] = set()
        banned: set[str] = set()
        prefixes: set[str] = set()
        for w in spec.banned_words:
            base = w.lower().strip(" ,")
            # Plurals and possessives too: a model kept from "wheel" reaches for "wheels" or
            # "wheel's" next ("'" may not follow a banned word at all).
            for form in (base, base + "s", base + "es"):
                for cased in (form, capitalized(form)):
                    if cased and _WORD_RE.match(cased) and len(cased) <= self.L:
                        banned.add(cased)
            if len(base) >= PREFIX_BAN_MIN and _WORD_RE.match(base):
                prefixes.update((base, capitalized(base)))
        self.banned = frozenset(banned)
        self.prefixes = frozenset(prefixes)

    def tail(self, n: int) -> str:
        name = f"tail{n}"
        if n not in self._tails:
            self._tails.add(n)
            self.out.append(f"{name} ::= {_char_class(_CH_REST)}{{0,{n}}}")
        return name

    def word_except(self, cores: frozenset[str]) -> str:
        """Rule name of a word (optional trailing comma) whose core is not in ``cores``."""
        cores = frozenset(c for c in cores | self.banned if 1 <= len(c) <= self.L)
        if cores in self._except:
            return self._except[cores]
        if not cores:
            name = "word"
            self.out.append(
                f"word ::= {_char_class(_CH_FIRST)} {_char_class(_CH_REST)}{{0,{self.L - 1}}}"
            )
            self._except[cores] = name
            return name
        name = f"wordx{len(self._except)}"
        self._except[cores] = name
        self.out.append(f"{name} ::= {name}c0")
        counter = [0]

        def node(prefix: str, rule: str) -> None:
            d = len(prefix)
            kids = sorted({c[d] for c in cores if len(c) > d and c.startswith(prefix)})
            alts: list[str] = []
            for ch in kids:
                nxt = prefix + ch
                if nxt in self.prefixes:
                    continue  # nothing may start with this word
                if d + 1 == self.L:  # the word must end after this character
                    if nxt not in cores:
                        alts.append(_lit(ch))
                    continue
                counter[0] += 1
                sub = f"{name}c{counter[0]}"
                alts.append(f"{_lit(ch)} {sub}")
                node(nxt, sub)
            pool = _CH_FIRST if d == 0 else _CH_REST
            other = "".join(c for c in pool if c not in kids)
            if other:
                rest = self.L - d - 1
                cls = _char_class(other)
                alts.append(f"{cls} {self.tail(rest)}" if rest else cls)
            body = " | ".join(alts)
            can_end = d >= 1 and prefix not in cores
            self.out.append(f"{rule} ::= ({body}){'?' if can_end else ''}")

        node("", f"{name}c0")
        return name


def _verb_rule(spec: GrammarSpec, verbs: Sequence[str] | None = None, name: str = "verb") -> str:
    """``name ::=`` one of ``verbs`` (default: the spec's whitelist), capitalized; any
    capitalized word when there is no whitelist."""
    verbs = spec.verbs if verbs is None else verbs
    if verbs is None:
        return f"{name} ::= [A-Z] [a-z]{{1,{spec.max_word_chars - 1}}}"
    return f"{name} ::= " + " | ".join(_lit(capitalized(v)) for v in verbs)


def _phrase_rules(spec: GrammarSpec) -> list[str]:
    """Steps about the spec's phrases only: "Verb the P" or "Verb the P prep the Q", Q another
    phrase than P ("Place the dishes on the dishes" is not a step); a paired verb always has Q."""
    phrases = list(dict.fromkeys(spec.phrases))
    n = len(phrases)
    paired = list(spec.paired_verbs) if n > 1 else []
    single = None if spec.verbs is None else [v for v in spec.verbs if v not in spec.paired_verbs]
    the = _lit(" the ")
    alts = []
    rules: list[str] = []
    if single is None or single:
        alts.append(f"verb {the} ({' | '.join(f'np{i}' for i in range(n))})")
        rules.append(_verb_rule(spec, single))
    if paired:
        alts.append(f"pverb {the} ({' | '.join(f'pair{i}' for i in range(n))})")
        rules.append(_verb_rule(spec, paired, "pverb"))
    rules.insert(0, "text ::= " + " | ".join(alts))
    if n > 1:
        rules.append("prep ::= " + " | ".join(_lit(p) for p in PHRASE_PREPOSITIONS))
    for i, phrase in enumerate(phrases):
        others = " | ".join(_lit(q) for j, q in enumerate(phrases) if j != i)
        second = f"{_lit(' ')} prep {the} ({others})"
        rules.append(f"np{i} ::= {_lit(phrase)}" + (f" ({second})?" if n > 1 else ""))
        if paired:
            rules.append(f"pair{i} ::= {_lit(phrase)} {second}")
    return rules


def _text_rules(spec: GrammarSpec) -> list[str]:
    if spec.phrases:
        return _phrase_rules(spec)
    r = _Rules(spec)
    more = spec.max_step_words - 1
    rules: list[str] = []
    word = r.word_except(frozenset())
    if more:
        rules.append(f'free{more} ::= ({SEP} {word}){{0,{more}}}')
    rules.append(_verb_rule(spec))
    banned = [w for w in (_words_of(s) for s in spec.banned_steps) if w]
    if not banned:
        rules.insert(0, f"text ::= verb free{more}" if more else "text ::= verb")
        return rules + r.out
    # With a verb whitelist the first word is one of its verbs; a banned step can only be
    # followed through a one-word verb of the list (a phrasal "Pick up" is not tracked).
    allowed_all = None if spec.verbs is None else [capitalized(v) for v in spec.verbs]
    allowed = None if allowed_all is None else frozenset(v for v in allowed_all if " " not in v)
    # A trie of the banned word sequences: a step may follow a banned step's words only as long
    # as it leaves the path somewhere (another word, an extra word, or an earlier end).
    trie: dict = {}
    for words in banned:
        if len(words) > spec.max_step_words:
            continue
        n = trie
        for w in words:
            n = n.setdefault(w, {})
        n[None] = True
    frees: set[int] = {more} if more else set()

    def free(k: int) -> str:
        if k not in frees:
            frees.add(k)
            rules.append(f'free{k} ::= ({SEP} {word}){{0,{k}}}')
        return f"free{k}"

    count = [0]

    def node(n: dict, depth: int, rule: str) -> None:
        alts: list[str] = []
        kids = {w: c for w, c in n.items() if w is not None}
        cores = frozenset(w.rstrip(",") for w in kids)
        left = spec.max_step_words - depth  # words still allowed after this node
        if depth == 0:
            for w, child in sorted(kids.items()):
                if not re.fullmatch(r"[A-Z][a-z]+", w) or len(w) > spec.max_word_chars:
                    continue
                if allowed is not None and w not in allowed:
                    continue  # the whitelist already keeps this step out
                if None in child and len(child) == 1 and left - 1 == 0:
                    continue  # a banned one-word step with no room to extend
                count[0] += 1
                sub = f"ban{count[0]}"
                alts.append(f"{_lit(w)} {sub}")
                node(child, 1, sub)
            verbs_taken = sorted(w for w in kids if re.fullmatch(r"[A-Z][a-z]+", w))
            if allowed is not None:
                rest = [v for v in allowed_all if v not in verbs_taken]
                if rest:
                    rules.append("verbx ::= " + " | ".join(_lit(v) for v in rest))
                    alts.append(f"verbx {free(left - 1)}" if left - 1 else "verbx")
            elif verbs_taken:
                rules.append("verbx ::= " + _verb_except(spec, frozenset(verbs_taken)))
                alts.append(f"verbx {free(left - 1)}" if left - 1 else "verbx")
            else:
                alts.append(f"verb {free(left - 1)}" if left - 1 else "verb")
            rules.append(f"{rule} ::= {' | '.join(alts)}")
            return
        if left > 0:
            for w, child in sorted(kids.items()):
                if w in r.banned or w.rstrip(",") in r.banned:
                    continue
                if None in child and len(child) == 1 and left - 1 == 0:
                    continue
                count[0] += 1
                sub = f"ban{count[0]}"
                alts.append(f'" " {_lit(w)} {sub}')
                node(child, depth + 1, sub)
            other = r.word_except(cores)
            alts.append(f'" " {other} {free(left - 1)}' if left - 1 else f'" " {other}')
            # A comma before the next word also leaves the banned path.
            alts.append(f'", " {word} {free(left - 1)}' if left - 1 else f'", " {word}')
        body = " | ".join(alts) if alts else '""'
        rules.append(f"{rule} ::= ({body}){'' if None in n else '?'}")

    node(trie, 0, "text")
    return rules + r.out


def _verb_except(spec: GrammarSpec, taken: frozenset[str]) -> str:
    """A capitalized verb that is none of ``taken`` (a character trie, bounded length)."""
    L = spec.max_word_chars
    lower = "abcdefghijklmnopqrstuvwxyz"

    def node(prefix: str) -> str:
        d = len(prefix)
        kids = sorted({t[d] for t in taken if len(t) > d and t.startswith(prefix)})
        pool = "ABCDEFGHIJKLMNOPQRSTUVWXYZ" if d == 0 else lower
        alts: list[str] = []
        for ch in kids:
            nxt = prefix + ch
            if d + 1 == L:
                if nxt not in taken:
                    alts.append(_lit(ch))
                continue
            alts.append(f"{_lit(ch)} {node(nxt)}")
        other = "".join(c for c in pool if c not in kids)
        if other:
            rest = L - d - 1
            if d == 0:
                alts.append(f"{_char_class(other)} [a-z]{{1,{rest}}}")
            else:
                cls = _char_class(other)
                alts.append(f"{cls} [a-z]{{0,{rest}}}" if rest else cls)
        body = " | ".join(alts)
        can_end = d >= 2 and prefix not in taken
        return f"({body}){'?' if can_end else ''}"

    return node("")


def _longest_verb(spec: GrammarSpec) -> int:
    if spec.verbs is None:
        return spec.max_word_chars
    return max(len(v) for v in spec.verbs)


def max_chars(spec: GrammarSpec) -> int:
    """Characters of the longest answer the grammar admits."""
    p_hi = spec.phases[1]
    s_hi = spec.steps[1]
    # First word at most _longest_verb; each further word: space + chars + comma.
    text = _longest_verb(spec) + (spec.max_step_words - 1) * (spec.max_word_chars + 2)
    if spec.phrases:
        longest = max(len(p) for p in spec.phrases)
        prep = max(len(p) for p in PHRASE_PREPOSITIONS)
        text = max(text, _longest_verb(spec) + 2 * (len(" the ") + longest) + 1 + prep)
    total = 0
    for i in range(1, p_hi + 1):
        total += len(f"Phase {i}.\n")
        for k in range(1, s_hi + 1):
            total += len(f"Step {k}. ") + text + 2
    return total


def max_tokens(spec: GrammarSpec) -> int:
    """A token budget the grammar's longest answer fits in (plus one for end-of-text)."""
    return max_chars(spec) + 1
