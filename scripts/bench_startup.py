"""CLI start-up: wall and CPU seconds of ``localbt --help`` and ``localbt validate FILE``.

Each command runs ``--repeat`` times in a fresh interpreter; the CPU time is the child's user +
system time (``resource.getrusage(RUSAGE_CHILDREN)``), which a loaded machine inflates far less
than wall time. Also lists the heavy modules each command imported (goal: none, under 0.3 s).

    .venv/bin/python scripts/bench_startup.py [--repeat 10]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

from localbt.config import REPO_DIR

HEAVY = (
    "torch",
    "numpy",
    "faiss",
    "llama_cpp",
    "sentence_transformers",
    "matplotlib",
    "behaviortreepy",
    "localbt.pipeline",
    "localbt.evaluation.runner",
)
PROBE = (
    "import sys, json\nfrom localbt.cli import main\nrc = main(%r)\n"
    "print(json.dumps(sorted(sys.modules)), file=sys.stderr)\nsys.exit(rc)"
)


def _child_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def measure(argv: list[str], repeat: int) -> tuple[float, float, list[str]]:
    """Median wall and CPU seconds of ``python -m localbt ARGV``, and the heavy modules loaded."""
    walls, cpus = [], []
    for _ in range(repeat):
        c0, t0 = _child_cpu(), time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "localbt", *argv],
            check=True,
            stdout=subprocess.DEVNULL,
            cwd=REPO_DIR,
        )
        walls.append(time.perf_counter() - t0)
        cpus.append(_child_cpu() - c0)
    done = subprocess.run(
        [sys.executable, "-c", PROBE % (argv,)],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO_DIR,
    )
    modules = set(json.loads(done.stderr.strip().splitlines()[-1]))
    return statistics.median(walls), statistics.median(cpus), [m for m in HEAVY if m in modules]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument(
        "--file",
        default=str(REPO_DIR / "kb" / "wheel-assembly.json"),
        help="the FILE of `localbt validate FILE`",
    )
    args = ap.parse_args()
    print(
        f"{'command':40s} {'wall s':>7s} {'cpu s':>6s}  heavy modules imported"
        f"  (median of {args.repeat})"
    )
    rows = [
        (["--help"], "localbt --help"),
        (["validate", args.file], "localbt validate kb/wheel-assembly.json"),
        ([], "python -c pass (the interpreter alone)"),
    ]
    for argv, label in rows:
        if argv:
            wall, cpu, heavy = measure(argv, args.repeat)
        else:
            wall, cpu, heavy = _interpreter(args.repeat)
        print(f"{label:40s} {wall:7.3f} {cpu:6.3f}  {', '.join(heavy) or 'none'}")
    return 0


def _interpreter(repeat: int) -> tuple[float, float, list[str]]:
    walls, cpus = [], []
    for _ in range(repeat):
        c0, t0 = _child_cpu(), time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        walls.append(time.perf_counter() - t0)
        cpus.append(_child_cpu() - c0)
    return statistics.median(walls), statistics.median(cpus), []


if __name__ == "__main__":
    sys.exit(main())
