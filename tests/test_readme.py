"""The README's parameter table is the one the code documents, and its commands exist."""
from pathlib import Path

from mps.params import parameter_table

ROOT = Path(__file__).resolve().parent.parent


def test_parameter_table_matches_params():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert parameter_table() in readme, (
        "README.md's parameter table is out of date: paste mps.params.parameter_table()")


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    test_cmd = ".venv/bin/python -m pytest tests"
    assert f"```bash\n{test_cmd}\n```" in readme
    assert ci.rstrip().splitlines()[-1] == test_cmd
