"""Documentation that must not drift from the code: the README's tables against the
code's names (both ways), and the env docstring's table of config keys."""

from pathlib import Path

from agents.controllers import CONTROLLERS
from envs.actions import ACTION_MODES
from envs.braking_env import QuarterCarBrakingEnv
from envs.config import default_config
from envs.control_period import INFO_KEYS, REWARD_TERMS
from envs.friction import FRICTION_MODELS, surfaces
from envs.observation import OBSERVATION_NAMES
from train.scenarios import SUITES

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _table(text: str, header: str) -> list[list[str]]:
    """The body rows (cells stripped) of the Markdown table whose header row starts with
    ``| header |``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {header} |"))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def _names(cell: str) -> list[str]:
    """The names of a first-column cell: ``a, b`` or `` `a` `` forms."""
    return [n.strip().strip("`").strip('"') for n in cell.split(",")]


def test_readme_config_table_matches_default_config():
    rows = {r[0]: r[1] for r in _table(README, "key")}
    defaults = default_config()
    assert set(rows) == set(defaults)
    for key, value in defaults.items():
        assert rows[key] == "`" + repr(value).replace("'", '"') + "`", key


def test_env_docstring_table_names_every_config_key_and_no_other():
    doc = QuarterCarBrakingEnv.__doc__
    names = [n for r in _table("\n".join(x.strip() for x in doc.splitlines()), "key")
             for n in _names(r[0])]
    assert sorted(names) == sorted(default_config())


def test_readme_controllers_suites_modes_observation_and_info_match_the_code():
    assert sorted(_names(r[0])[0] for r in _table(README, "controller")) == sorted(CONTROLLERS)
    assert {r[0] for r in _table(README, "suite")} == set(SUITES)
    assert [_names(r[0])[0] for r in _table(README, "mode")] == list(ACTION_MODES)
    assert tuple(r[1] for r in _table(README, "index")) == OBSERVATION_NAMES
    info = {r[0]: r[1] for r in _table(README, "info key")}
    listed = [n for cell in info for n in _names(cell)]
    assert sorted(listed) == sorted((*INFO_KEYS, "reward_terms"))
    reward_row = next(v for k, v in info.items() if k == "reward_terms")
    assert _names(reward_row) == list(REWARD_TERMS)


def test_readme_names_every_friction_model_and_surface_preset():
    for name in FRICTION_MODELS:
        assert f"`{name}`" in README, name
        for preset in surfaces(name):
            assert f"`{preset}`" in README, (name, preset)


def test_ci_runs_the_readme_test_commands_and_no_other():
    """The install line's pip step, then exactly the README's test lines, in order."""
    ci = (ROOT / ".ci" / "run").read_text()
    block = README.split("```bash", 1)[1].split("```", 1)[0].strip().splitlines()
    install, tests = block[0], block[1:]
    assert tests and all(line.startswith("python -m pytest") for line in tests)
    assert [line for line in ci.splitlines() if "pytest" in line and not line.startswith("#")] \
        == tests
    pip_step = install.split("&&")[0].replace("pip install", "python -m pip install --quiet")
    assert pip_step.strip() in ci
