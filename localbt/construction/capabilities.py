"""What a robot can do: its capability verb list L and the threshold of the primitive test.

The paper (section 3.2) calls a step primitive when its verb is close enough to a verb of L.
L differs from robot to robot, so it lives in a profile (YAML or JSON file, or ``--verbs``), not
in code. The default profile is the paper's L with the threshold calibrated for our encoder
(all-MiniLM-L6-v2), see ``docs/construction.md`` (written by ``scripts/construct_report.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from localbt.config import DEFAULT_VERBS
from localbt.construction.palette import Palette, default_palette, load_palette, parse_mapping
from localbt.errors import FormatError, UsageError
from localbt.files import TextFileKind, read_text_file
from localbt.text import is_verb_name

#: How a verb is turned into encoder input (see ``localbt.construction.grounding.encode_verb``). Chosen by
#: cross-validated F1 on ``localbt/data/verbs_labeled.tsv`` (table in docs/construction.md).
DEFAULT_ENCODING = "must-delta"
#: The angular-similarity threshold that goes with ``DEFAULT_ENCODING``. The paper's 0.5 was set
#: for the Universal Sentence Encoder; with MiniLM it would mark every verb non-primitive.
DEFAULT_THRESHOLD = 0.3137
ENCODINGS: tuple[str, ...] = (
    "bare",
    "infinitive",
    "carrier",
    "carrier-delta",
    "imperative-delta",
    "must-delta",
)


@dataclass(frozen=True)
class RobotProfile:
    """A robot's capability verbs, the similarity threshold and the verb encoding."""

    name: str = "default"
    verbs: tuple[str, ...] = DEFAULT_VERBS
    threshold: float = DEFAULT_THRESHOLD
    encoding: str = DEFAULT_ENCODING
    #: The robot's skill nodes; None means the default palette (``localbt.construction.palette``).
    palette: Palette | None = field(default=None, compare=False)

    @property
    def skills(self) -> Palette:
        return self.palette or default_palette()

    def __post_init__(self) -> None:
        if not self.verbs:
            raise UsageError(f"robot profile {self.name!r} has an empty verb list")
        for verb in self.verbs:
            if not is_verb_name(verb):
                raise UsageError(
                    f"robot profile {self.name!r}: verb {verb!r} must be lowercase words "
                    "(e.g. 'pick' or 'pick up')"
                )
        if len(set(self.verbs)) != len(self.verbs):
            raise UsageError(f"robot profile {self.name!r} lists a verb twice: {self.verbs}")
        if not (-1.0 <= self.threshold <= 1.0):
            raise UsageError(
                f"robot profile {self.name!r}: threshold {self.threshold} must lie within -1..1"
            )
        if self.encoding not in ENCODINGS:
            raise UsageError(
                f"robot profile {self.name!r}: encoding {self.encoding!r} is not one of "
                f"{', '.join(ENCODINGS)}"
            )

    def with_verbs(self, verbs: tuple[str, ...]) -> RobotProfile:
        return RobotProfile(self.name, verbs, self.threshold, self.encoding, self.palette)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "verbs": list(self.verbs),
            "threshold": self.threshold,
            "encoding": self.encoding,
            "palette": self.skills.name,
        }


def default_profile() -> RobotProfile:
    """The paper's L with the calibrated threshold."""
    return RobotProfile()


def parse_verbs(text: str) -> tuple[str, ...]:
    """``"pick, Drop,push"`` -> ``("pick", "drop", "push")`` (for ``--verbs``)."""
    verbs = tuple(v.strip().lower() for v in text.split(","))
    if not text.strip() or any(not v for v in verbs):
        raise UsageError(f"--verbs {text!r}: give verbs separated by commas, e.g. 'pick,drop'")
    for verb in verbs:
        if not is_verb_name(verb):
            raise UsageError(f"--verbs: {verb!r} is not a verb (lowercase words only)")
    if len(set(verbs)) != len(verbs):
        raise UsageError(f"--verbs {text!r} lists a verb twice")
    return verbs


#: A robot profile file: unreadable is a usage error, not UTF-8 a format error naming the byte.
PROFILE_FILE = TextFileKind(
    missing="cannot read robot profile {path}: No such file or directory",
    directory="cannot read robot profile {path}: Is a directory",
    unreadable="cannot read robot profile {path}: {reason}",
    not_utf8="robot profile {path}:{line}: not UTF-8 (byte 0x{byte:02x})",
    error=UsageError,
)


def profile_of_palette(palette: Palette) -> RobotProfile:
    """The profile of a skill palette: its Actions' verbs are L."""
    if not palette.verbs:
        raise UsageError(f"palette {palette.name!r} has no Action with a verb")
    try:
        return RobotProfile(
            name=palette.name,
            verbs=palette.verbs,
            threshold=DEFAULT_THRESHOLD if palette.threshold is None else palette.threshold,
            encoding=palette.encoding or DEFAULT_ENCODING,
            palette=palette,
        )
    except UsageError as exc:
        raise FormatError(f"palette {palette.name!r}: {exc}") from None


def load_profile(path: str | Path) -> RobotProfile:
    """Read a profile file (``.yaml``/``.yml`` or ``.json``): ``name``, ``verbs``, optional
    ``threshold`` and ``encoding``; or a skill palette (a file with ``skills``, or a
    BehaviorTree.CPP TreeNodesModel ``.xml``). Errors name the file and the field."""
    p = Path(path)
    if p.suffix.lower() == ".xml":
        return profile_of_palette(load_palette(p))
    text = read_text_file(p, PROFILE_FILE)
    data = parse_mapping(text, p)
    if isinstance(data, dict) and "skills" in data:
        return profile_of_palette(load_palette(p))
    if not isinstance(data, dict):
        raise FormatError(f"{p}: a robot profile must be a mapping with 'verbs'")
    unknown = sorted(map(str, set(data) - {"name", "verbs", "threshold", "encoding"}))
    if unknown:
        raise FormatError(f"{p}: unknown field(s) {', '.join(unknown)}")
    name = data.get("name", p.stem)
    if not isinstance(name, str) or not name.strip():
        raise FormatError(f"{p}: field 'name' must be a non-empty string")
    verbs = data.get("verbs")
    if isinstance(verbs, str):
        verbs = [v for v in verbs.split(",")]
    if not isinstance(verbs, list) or not all(isinstance(v, str) for v in verbs):
        raise FormatError(f"{p}: field 'verbs' must be a list of strings")
    threshold = data.get("threshold", DEFAULT_THRESHOLD)
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)):
        raise FormatError(f"{p}: field 'threshold' must be a number")
    encoding = data.get("encoding", DEFAULT_ENCODING)
    if not isinstance(encoding, str):
        raise FormatError(f"{p}: field 'encoding' must be a string")
    try:
        return RobotProfile(
            name=name.strip(),
            verbs=tuple(v.strip().lower() for v in verbs),
            threshold=float(threshold),
            encoding=encoding,
        )
    except UsageError as exc:
        raise FormatError(f"{p}: {exc}") from None
