"""The long fuzzing profile: many examples per input kind, counted instead of stopping at the first.

    nice -n 19 .venv/bin/python scripts/fuzz_long.py                  # 10,000 per kind
    nice -n 19 .venv/bin/python scripts/fuzz_long.py --kinds tree-xml --examples 2000
    nice -n 19 .venv/bin/python scripts/fuzz_long.py --max-seconds 600  # stop each kind early

Runs the strategies and checks of ``tests/fuzz_strategies.py`` (the same as the suite's
``tests/test_fuzz_*.py``, which stop at the first failure and shrink it) with a random seed, no
shrinking, and every failure counted: a *traceback* is an exception that left ``localbt``'s
error handling, a *violation* a broken contract (a two-line error, a file touched outside the
output folder, a half-written file, validate and export disagreeing), a *hang* an example over
the time bound (CPU time, with a wall-clock backstop: ``fuzz_strategies.bounded``), *memory*
one over the memory bound; *cpu s* is the process's CPU time for the kind (on a shared machine,
the wall-clock *seconds* measure the other jobs as much as this one). Prints one row per kind
and the first failures of each; exit 1 when any kind had a failure. The batch kinds load the
sentence encoder; what is loaded before the first example is frozen out of the collector's walks.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

from fuzz_strategies import (  # noqa: E402
    ENCODER_KINDS,
    KINDS,
    Hang,
    Kind,
    Leak,
    bounded,
    frozen_heap,
)
from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402


class _TimeUp(BaseException):
    """Stops a kind at ``--max-seconds`` (a BaseException: hypothesis does not record it)."""


@dataclass
class Tally:
    """What one kind's run found."""

    examples: int = 0
    tracebacks: int = 0
    violations: int = 0
    hangs: int = 0
    memory: int = 0
    seconds: float = 0.0
    #: The process's CPU time (all threads): on a shared machine, what the kind itself cost.
    cpu_seconds: float = 0.0
    stopped_early: bool = False
    first: list[str] = field(default_factory=list)

    @property
    def failures(self) -> int:
        return self.tracebacks + self.violations + self.hangs + self.memory


def run_kind(kind: Kind, examples: int, max_seconds: float | None, seed_value: int) -> Tally:
    """``examples`` examples of ``kind``, each checked within the bounds; nothing stops the run
    but ``max_seconds``."""
    tally = Tally()
    began = time.monotonic()
    cpu_began = time.process_time()

    @settings(
        max_examples=examples,
        database=None,
        deadline=None,
        derandomize=False,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @seed(seed_value)
    @given(kind.strategy)
    def prop(value: object) -> None:
        if max_seconds is not None and time.monotonic() - began > max_seconds:
            raise _TimeUp
        tally.examples += 1
        try:
            with bounded():
                kind.check(value)
        except Hang:
            tally.hangs += 1
            note = "hang"
        except Leak:
            tally.memory += 1
            note = "memory"
        except AssertionError as exc:
            tally.violations += 1
            note = f"violation: {str(exc)[:300]}"
        except Exception:
            tally.tracebacks += 1
            note = "traceback: " + traceback.format_exc(limit=-3)[-600:]
        else:
            return
        if len(tally.first) < 3:
            tally.first.append(f"{note}\n    input: {value!r:.300}")

    try:
        prop()
    except _TimeUp:
        tally.stopped_early = True
    tally.seconds = time.monotonic() - began
    tally.cpu_seconds = time.process_time() - cpu_began
    return tally


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--examples", type=int, default=10_000, help="per kind (default 10000)")
    parser.add_argument("--kinds", default=",".join(KINDS), help="comma-separated kinds")
    parser.add_argument("--max-seconds", type=float, default=None, help="stop a kind after this")
    parser.add_argument("--seed", type=int, default=28, help="hypothesis seed (default 28)")
    args = parser.parse_args(argv)
    names = [k.strip() for k in args.kinds.split(",") if k.strip()]
    unknown = [n for n in names if n not in KINDS]
    if unknown:
        parser.error(f"unknown kind(s) {', '.join(unknown)} (known: {', '.join(KINDS)})")
    print(
        f"{'kind':<13} {'examples':>8} {'tracebacks':>10} {'violations':>10} {'hangs':>5} "
        f"{'memory':>6} {'seconds':>8} {'cpu s':>7}",
        flush=True,
    )
    if ENCODER_KINDS & set(names):  # loaded before the first example, not inside its bound
        from localbt.encoder import get_encoder

        get_encoder().encode(["warm up"])
    failed = False
    with frozen_heap():  # what is loaded by now stays out of each full collection's walk
        for name in names:
            tally = run_kind(KINDS[name], args.examples, args.max_seconds, args.seed)
            early = "  (stopped at --max-seconds)" if tally.stopped_early else ""
            print(
                f"{name:<13} {tally.examples:>8} {tally.tracebacks:>10} {tally.violations:>10} "
                f"{tally.hangs:>5} {tally.memory:>6} {tally.seconds:>8.0f} "
                f"{tally.cpu_seconds:>7.0f}{early}",
                flush=True,
            )
            for line in tally.first:
                print(f"  {line}", flush=True)
            failed = failed or tally.failures > 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
