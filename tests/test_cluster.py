"""docs/cluster.md's recipe: its ``ray`` commands and options exist in the installed Ray,
the sweep command takes what it gives, and the slow test that sweeps on a Ray head
started here (tests/test_sweep.py) follows the same steps."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from train.__main__ import build_parser

ROOT = Path(__file__).resolve().parents[1]
RECIPE = (ROOT / "docs" / "cluster.md").read_text()


def _ray_commands() -> list[list[str]]:
    """The ``ray ...`` lines of the page's bash blocks, split into words."""
    lines = [ln.strip() for block in re.findall(r"```bash\n(.*?)```", RECIPE, re.S)
             for ln in block.splitlines()]
    return [shlex.split(ln) for ln in lines if ln.startswith("ray ")]


def _option(word: str) -> str:
    return word.split("=", 1)[0]


def test_the_recipe_s_ray_commands_and_options_exist_in_the_installed_ray():
    pytest.importorskip("ray")
    from ray.scripts.scripts import cli

    commands = _ray_commands()
    assert [c[1] for c in commands] == ["get-auth-token", "start", "start", "status"]
    for words in commands:
        command = cli.commands[words[1]]
        known = {o for p in command.params for o in (*p.opts, *p.secondary_opts)}
        for word in words[2:]:
            if word.startswith("-"):
                assert _option(word) in known, (words, word)
    assert "`ray stop`" in RECIPE and "stop" in cli.commands


def test_the_recipe_s_sweep_options_are_the_sweep_command_s():
    assert "`--address auto`" in RECIPE and "shared filesystem" in RECIPE
    args = build_parser()[0].parse_args(
        ["sweep", "--config", "train/sweeps/smoke.yml", "--out", "/shared/runs/sweep_smoke",
         "--address", "auto"])
    assert args.address == "auto" and args.out == Path("/shared/runs/sweep_smoke")
    resumed = build_parser()[0].parse_args(
        ["sweep", "--out", "/shared/runs/sweep_smoke", "--resume", "--address", "auto"])
    assert resumed.resume and resumed.config is None


def test_the_local_head_test_follows_the_recipe():
    """tests/test_sweep.py's head starts with the recipe's head options (its own added),
    with the token in the environment, and its sweep joins with the recipe's --address."""
    from test_sweep import HEAD_OPTIONS, HERE_OPTIONS, SWEEP_ADDRESS

    head = next(c for c in _ray_commands() if c[1] == "start" and "--head" in c)
    worker = next(c for c in _ray_commands() if c[1] == "start" and "--head" not in c)
    assert [_option(w) for w in head[2:]] == [_option(o) for o in HEAD_OPTIONS]
    assert not {_option(o) for o in HERE_OPTIONS} & {_option(o) for o in HEAD_OPTIONS}
    assert [_option(w) for w in worker[2:]] == ["--address"]
    assert f"`--address {SWEEP_ADDRESS}`" in RECIPE
    source = (ROOT / "tests" / "test_sweep.py").read_text()
    assert re.search(r'"--address",\s*SWEEP_ADDRESS\]', source)
    assert "RAY_AUTH_TOKEN" in source and "RAY_AUTH_TOKEN" in RECIPE
