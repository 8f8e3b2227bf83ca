"""The README's assumptions section lists every reconstructed parameter of the domain file,
with its current value, and names the commands a new user runs."""
from pathlib import Path

from hdca_mj.agent.domain import load_domain

README = Path(__file__).resolve().parents[1] / "README.md"


def test_assumptions_list_every_parameter_with_its_value():
    text = README.read_text()
    section = text[text.index("## Assumptions"):]
    for p in load_domain().all_parameters():
        row = f"| `{p.name}` | {p.value:g} | {p.unit} |"
        assert row in section, f"README assumptions: missing or stale row for {p.name}"


def test_readme_gives_the_two_setup_commands_and_ci_runs_the_test_one():
    text = README.read_text()
    assert "make demo" in text and "make test" in text
    ci = (README.parent / ".ci" / "run").read_text()
    assert "make test" in ci
