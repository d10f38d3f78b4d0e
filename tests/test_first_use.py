"""What a first run shows: time-stamped phase messages, a training bar that counts the
steps that really run, and the ``python -m envs`` table's columns (the demo's phases:
tests/test_readme.py, on its documented run)."""

import json
import re
import time
from types import SimpleNamespace

from conftest import bar_counts, stamped_messages
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

from envs import demo as envs_demo
from train import progress
from train.train import steps_to_run, train

TINY = """
QuarterCarBraking-v0:
  n_envs: 12
  policy: MlpPolicy
  interface: {kind: rate, max_step: 0.05, scale_observations: true}
  warm_start: {controller: slip_tracking, steps: 50, epochs: 1}
  n_steps: 32
  batch_size: 96
  n_epochs: 1
  policy_kwargs: {net_arch: [16, 16]}
"""


def test_rounding_to_whole_collections():
    ppo = SimpleNamespace(n_steps=128, n_envs=48)
    assert steps_to_run(ppo, 400_000) == (405_504, 6144)  # 66 rollouts
    assert steps_to_run(ppo, 6144) == (6144, 6144)
    sac = SimpleNamespace(train_freq=TrainFreq(1, TrainFrequencyUnit.STEP), n_envs=12)
    assert steps_to_run(sac, 100) == (108, 12)
    by_episode = SimpleNamespace(train_freq=TrainFreq(1, TrainFrequencyUnit.EPISODE), n_envs=4)
    assert steps_to_run(by_episode, 100) == (None, 4)  # not known in advance


def test_training_bar_counts_the_steps_that_run_and_phases_are_stamped(tmp_path, capsys):
    config = tmp_path / "tiny.yml"
    config.write_text(TINY)
    train("ppo", seed=0, timesteps=500, out=tmp_path / "run", config=config,
          models=("parameter_based",), checkpoint_freq=10**6, eval_freq=10**6)
    err = capsys.readouterr().err
    ran = json.loads((tmp_path / "run" / "timing.json").read_text())["steps"]
    assert ran == 768  # 500 rounded up to two rollouts of 32 periods of 12 cars
    counts = bar_counts(err, "PPO")
    assert counts and all(total == ran and n <= total for n, total in counts)
    assert counts[-1] == (ran, ran)
    messages = stamped_messages(err)
    times = [t for t, _ in messages]
    assert times == sorted(times)
    text = "\n".join(m for _, m in messages)
    for phase in ("setting up PPO in", "measuring the observation scale",
                  "warm start: recording slip_tracking", "warm start: fitting",
                  "training PPO for 768 steps (500 asked, rounded up to whole collections "
                  "of 384: 32 periods of 12 cars)"):
        assert phase in text, phase


def test_a_command_inside_another_keeps_its_clock():
    @progress.timed
    def inner():
        return progress.elapsed()

    @progress.timed
    def outer():
        time.sleep(0.05)
        return inner()

    assert outer() >= 0.05
    assert inner() < 0.05


def _spans(line: str) -> list[tuple[int, int]]:
    """Start and end of each cell: runs of text with single spaces inside."""
    return [m.span() for m in re.finditer(r"\S+(?: \S+)*", line)]


def test_envs_table_headers_sit_over_their_columns(capsys):
    envs_demo.main(["--v0", "15"])
    lines = capsys.readouterr().out.splitlines()
    header, rows = lines[1], lines[2:-1]
    assert len(rows) == 2 * len(envs_demo.ROADS) == 10  # every built-in model, two runs
    head = _spans(header)
    assert len(head) == len(envs_demo.COLUMNS)
    for row in rows:
        cells = _spans(row)
        assert len(cells) == len(head), row
        for (h0, h1), (c0, c1), (_, _, align) in zip(head, cells, envs_demo.COLUMNS,
                                                    strict=True):
            assert (h0 == c0) if align == "<" else (h1 == c1), (header, row)
