"""The project's main job: train a small PPO policy, then compare it with the baselines.

    python -m train demo [--timesteps 400000] [--pretrained] [--suite demo]
                         [--seed 0] [--out runs/demo] [--overwrite]

1. Unless ``--pretrained``: trains PPO with ``train/hyperparams/ppo.yml`` (the shipped
   policy's setup: residual actions on ``peak_seeking``) on the five built-in friction
   models for ``--timesteps`` steps, rounded up to whole rollouts, into ``OUT/train``
   (:func:`train.train.train`; checkpoints, and a periodic evaluation every quarter of
   the run, no more often than every ``EVAL_EVERY`` steps: :func:`training_options`).
2. Evaluates the policy just trained, the shipped ones (``agents.load_pretrained``: the
   valve policy on the valves of the hydraulic modulator) and the baselines (slip
   tracking, peak seeking, rule-based ABS, full pressure) on ``--suite`` (``demo``: 16
   stops from both the ``standard`` and the ``surfaces`` suite), into
   ``OUT/evaluation`` (``results.csv``, ``summary.md``, ``distance_ratio.png``, one trace
   figure per scenario), and prints the table, then one line naming the table's row of
   the policy trained here (``final_model``) with its mean distance ratio beside
   ``slip_tracking``'s and ``peak_seeking``'s (:func:`trained_here`).

A non-empty ``OUT`` is refused unless ``--overwrite``, which first removes ``OUT/train``
and ``OUT/evaluation`` (other files stay). Each phase (compiling the friction models'
kernels, the observation scale, training, evaluation, plotting) announces itself on
stderr with the seconds since the demo began, and the long ones show a progress bar
(:mod:`train.progress`); the tables go to stdout.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np

from agents.pretrained import pretrained_names

from . import progress
from .cli import prepare_out
from .evaluate import PRETRAINED_PREFIX, evaluate, unique_labels
from .train import train

DEMO_BASELINES = ("slip_tracking", "peak_seeking", "rule_based", "full_pressure")
DEMO_TIMESTEPS = 400_000
EVAL_EVERY = 100_000  # [steps] the fewest between periodic evaluations (12 stops each)
COMPARED = ("slip_tracking", "peak_seeking")  # the baselines the trained policy's line names


def training_options(timesteps: int) -> dict:
    """The demo's ``checkpoint_freq`` and ``eval_freq`` for a run of ``timesteps``."""
    return {"checkpoint_freq": max(timesteps // 4, 1),
            "eval_freq": max(timesteps // 4, EVAL_EVERY)}


def demo_training_command(out: Path, timesteps: int, seed: int, resume: Path) -> str:
    """The ``python -m train train`` command that continues the demo's training (into
    ``OUT/train``) from the checkpoint ``resume``."""
    options = training_options(timesteps)
    return shlex.join(["python", "-m", "train", "train", "--algo", "ppo", "--seed", str(seed),
                       "--timesteps", str(timesteps), "--out", str(Path(out) / "train"),
                       "--checkpoint-freq", str(options["checkpoint_freq"]),
                       "--eval-freq", str(options["eval_freq"]), "--resume", str(resume)])


def trained_here(rows: list[dict], label: str) -> str:
    """The line that names the trained policy's row (``label``) and compares its mean
    distance ratio over the suite's episodes with :data:`COMPARED`'s."""
    def mean(policy: str) -> float:
        return float(np.mean([r["distance_ratio"] for r in rows if r["policy"] == policy]))

    ours = mean(label)
    others = ", ".join(f"{b} {mean(b):.3f}" for b in COMPARED)
    beaten = [b for b in COMPARED if ours < mean(b)]
    verdict = (f"shorter than {' and '.join(beaten)}" if beaten
               else f"not shorter than {' nor '.join(COMPARED)}")
    return (f"the policy trained here: {label}, mean distance ratio {ours:.3f} vs {others} "
            f"over the {len(rows) // len({r['policy'] for r in rows})} stops ({verdict}; "
            "lower is better)")


@progress.timed
def demo(out: Path, timesteps: int = DEMO_TIMESTEPS, pretrained: bool = False,
         suite: str = "demo", seed: int = 0, overwrite: bool = False) -> list[dict]:
    """Run the demo (module docstring); returns the evaluation rows. A non-empty ``out``
    is refused unless ``overwrite`` (:func:`train.cli.prepare_out`)."""
    out = prepare_out(out, "demo", overwrite=overwrite)
    policies = []
    if not pretrained:
        progress.say(f"demo: training PPO ({timesteps:,} steps asked) into {out / 'train'}, "
                     f"then evaluating it on the {suite!r} suite")
        start = progress.elapsed()
        final = train("ppo", seed=seed, timesteps=timesteps, out=out / "train",
                      **training_options(timesteps))
        progress.say(f"demo: trained in {progress.elapsed() - start:.0f} s: {final}")
        policies.append(str(final))
    policies += [PRETRAINED_PREFIX + name for name in pretrained_names()]
    policies += list(DEMO_BASELINES)
    progress.say(f"demo: evaluating {', '.join(policies)} on the {suite!r} suite")
    rows = evaluate(policies, suite, out / "evaluation", seed=seed)
    if not pretrained:
        print("\n" + trained_here(rows, unique_labels(policies)[0]))
    progress.say(f"demo: done; results, plots and traces in {out / 'evaluation'}")
    return rows
