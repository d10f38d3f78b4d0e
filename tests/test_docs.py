"""Documentation that must not drift from the code."""

import re
from pathlib import Path

from envs.braking_env import QuarterCarBrakingEnv
from envs.config import default_config

ROOT = Path(__file__).resolve().parents[1]


def _config_rows(text: str) -> dict[str, str]:
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\|\s*([a-z_0-9]+)\s*\|\s*`([^`]*)`\s*\|", line)
        if m:
            rows[m.group(1)] = m.group(2)
    return rows


def test_readme_config_table_matches_default_config():
    rows = _config_rows((ROOT / "README.md").read_text())
    defaults = default_config()
    assert set(rows) == set(defaults)
    for key, value in defaults.items():
        assert rows[key] == repr(value).replace("'", '"'), key


def test_env_docstring_lists_every_config_key():
    doc = QuarterCarBrakingEnv.__doc__
    for key in default_config():
        stem = key.replace("_weight", "").split("_")[0]
        assert key in doc or f"{stem}_" in doc, key


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    block = readme.split("```bash", 1)[1].split("```", 1)[0].strip().splitlines()
    install, test = block[0], block[1]
    assert test.strip() in ci
    pip_step = install.split("&&")[0].replace("pip install", "python -m pip install --quiet")
    assert pip_step.strip() in ci
