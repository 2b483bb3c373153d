"""Jobs files: every bad line becomes that job's error; the file itself is read strictly."""

from __future__ import annotations

from pathlib import Path

import pytest

from localbt.batch.jobs import (
    JOB_OPTIONS,
    check_job_id,
    check_options,
    default_job_id,
    read_jobs,
    slug,
)
from localbt.commands.options import JOB_OPTION_NAMES
from localbt.errors import FormatError, UsageError
from localbt.generation.grammar import MAX_PHASES


def write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return p


def test_txt_ids_are_line_number_and_slug(tmp_path: Path) -> None:
    p = write(tmp_path, "jobs.txt", "# comment\nDesktop assembly\n\nMake coffee with coffee machine in 5 phases\n")
    jobs = read_jobs(p)
    assert [j.id for j in jobs] == ["002-desktop-assembly", "004-make-coffee-with-coffee-machine-in-5"]
    assert [j.line for j in jobs] == [2, 4]
    assert all(j.error is None for j in jobs)


def test_slug_is_ascii_and_bounded() -> None:
    assert slug("Café au lait — with milk!") == "cafe-au-lait-with-milk"
    assert len(slug("word " * 40)) <= 40
    assert slug("!!!") == "task"
    assert default_job_id(7, "Desktop assembly") == "007-desktop-assembly"


@pytest.mark.parametrize("bad", ["../../x", "/abs/path", ".hidden", "a/b", "", "x" * 101, "summary.json"])
def test_path_escaping_ids_are_refused(bad: str) -> None:
    with pytest.raises(ValueError):
        check_job_id(bad)


def test_jsonl_bad_lines_become_job_errors(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        "jobs.jsonl",
        "\n".join(
            [
                '{"id": "ok", "task": "Desktop assembly", "phases": 3}',
                '{"id": "../../x", "task": "Escape"}',
                '{"task": "   "}',
                "{not json",
                '{"id": "opt", "task": "Pack boxes", "colour": "red"}',
                '{"id": "ok", "task": "Duplicate id"}',
                '{"id": "ph", "task": "Pack boxes", "phases": 0}',
                '{"id": "vb", "task": "Pack boxes", "verbs": ["pick", "place"]}',
            ]
        )
        + "\n",
    )
    jobs = read_jobs(p)
    by_line = {j.line: j for j in jobs}
    assert by_line[1].error is None and by_line[1].options == {"phases": 3}
    assert "invalid id '../../x'" in by_line[2].error
    assert "blank or missing 'task'" in by_line[3].error
    assert "invalid JSON" in by_line[4].error and by_line[4].error.startswith("jobs.jsonl:4:")
    assert "unknown option 'colour'" in by_line[5].error
    assert "duplicate id 'ok' (first on line 1)" in by_line[6].error
    assert "phases must be" in by_line[7].error
    assert by_line[8].options == {"verbs": "pick,place"}
    # No invalid job carries an id that could leave the output folder.
    assert all("/" not in j.id and not j.id.startswith(".") for j in jobs)


def test_yaml_list_with_line_numbers(tmp_path: Path) -> None:
    p = write(
        tmp_path,
        "jobs.yaml",
        "jobs:\n  - task: Desktop assembly\n    expand: verbs\n  - Make tea\n  - task: Wash dishes\n    expand: sideways\n",
    )
    jobs = read_jobs(p)
    assert [j.line for j in jobs] == [2, 4, 5]
    assert jobs[0].options == {"expand": "verbs"} and jobs[0].error is None
    assert jobs[1].task == "Make tea" and jobs[1].id == "004-make-tea"
    assert "expand must be one of" in jobs[2].error


def test_unreadable_files_are_whole_batch_errors(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="does not exist"):
        read_jobs(tmp_path / "missing.txt")
    bad = write(tmp_path, "latin1.txt", b"Desktop assembly\nCaf\xe9\n")
    with pytest.raises(FormatError, match=r"latin1.txt:2: not UTF-8"):
        read_jobs(bad)
    with pytest.raises(UsageError, match="unknown type"):
        read_jobs(write(tmp_path, "jobs.csv", "a,b\n"))
    with pytest.raises(FormatError, match="invalid YAML"):
        read_jobs(write(tmp_path, "jobs.yaml", "jobs: [\n"))


def test_a_jobs_file_takes_the_options_of_the_command_line() -> None:
    """`generate`/`run` options and a job's own keys are one set, with one phase range."""
    assert set(JOB_OPTION_NAMES) | {"model"} == JOB_OPTIONS
    assert check_options({"phases": MAX_PHASES}) == {"phases": MAX_PHASES}
    with pytest.raises(ValueError, match=f"from 1 to {MAX_PHASES}"):
        check_options({"phases": MAX_PHASES + 1})
