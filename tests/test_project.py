"""The project's own promises: the README's two commands, and CI running the same tests."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```bash\n(.+?)\n```", text)


def test_readme_starts_with_the_two_commands() -> None:
    demo, tests = readme_commands()[:2]
    assert demo.endswith("omnijump demo")
    assert "pytest" in tests


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    tests = readme_commands()[1]
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci


def test_progress_line_counts_this_run_and_never_prints_inf(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from omnijump.progress import Progress

    bar = Progress(10, "jumps", initial=4)
    bar.step(4)  # resumed, nothing new done yet
    bar.step(6)
    bar.close()
    out = capsys.readouterr().out
    assert "4/10 jumps, 0.00/s, ETA --" in out
    assert "6/10 jumps" in out and "inf" not in out
