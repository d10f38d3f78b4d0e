"""The project's main job: train a small PPO policy, then compare it with the baselines.

    python -m train demo [--timesteps 400000] [--pretrained] [--suite demo]
                         [--seed 0] [--out runs/demo]

1. Unless ``--pretrained``: trains PPO with ``train/hyperparams/ppo.yml`` (rate actions)
   on the five built-in friction models for ``--timesteps`` steps, rounded up to whole
   rollouts, into ``OUT/train`` (:func:`train.train.train`; checkpoints, and a periodic
   evaluation every quarter of the run, no more often than every ``EVAL_EVERY`` steps).
2. Evaluates the policy just trained, the shipped ones (``agents.load_pretrained``: the
   valve policy on the valves of the hydraulic modulator) and the baselines (slip
   tracking, peak seeking, rule-based ABS, full pressure) on ``--suite`` (``demo``: 16
   stops from both the ``standard`` and the ``surfaces`` suite), into
   ``OUT/evaluation`` (``results.csv``, ``summary.md``, ``distance_ratio.png``, one trace
   figure per scenario), and prints the table.

Each phase (compiling the friction models' kernels, the observation scale, the warm
start, training, evaluation, plotting) announces itself on stderr with the seconds since
the demo began, and the long ones show a progress bar (:mod:`train.progress`); the result
table goes to stdout.
"""

from __future__ import annotations

from pathlib import Path

from agents.pretrained import pretrained_names

from . import progress
from .evaluate import PRETRAINED_PREFIX, evaluate
from .train import train

BASELINES = ("slip_tracking", "peak_seeking", "rule_based", "full_pressure")
DEMO_TIMESTEPS = 400_000
EVAL_EVERY = 100_000  # [steps] the fewest between periodic evaluations (12 stops each)


@progress.timed
def demo(out: Path, timesteps: int = DEMO_TIMESTEPS, pretrained: bool = False,
         suite: str = "demo", seed: int = 0) -> list[dict]:
    """Run the demo (module docstring); returns the evaluation rows."""
    policies = []
    if not pretrained:
        progress.say(f"demo: training PPO ({timesteps:,} steps asked) into {out / 'train'}, "
                     f"then evaluating it on the {suite!r} suite")
        start = progress.elapsed()
        final = train("ppo", seed=seed, timesteps=timesteps, out=out / "train",
                      eval_freq=max(timesteps // 4, EVAL_EVERY),
                      checkpoint_freq=max(timesteps // 4, 1),
                      overwrite=True)
        progress.say(f"demo: trained in {progress.elapsed() - start:.0f} s: {final}")
        policies.append(str(final))
    policies += [PRETRAINED_PREFIX + name for name in pretrained_names()]
    policies += list(BASELINES)
    progress.say(f"demo: evaluating {', '.join(policies)} on the {suite!r} suite")
    rows = evaluate(policies, suite, out / "evaluation", seed=seed)
    progress.say(f"demo: done; results, plots and traces in {out / 'evaluation'}")
    return rows
