"""The project's main job: train a small PPO policy, then compare it with the baselines.

    python -m train demo [--timesteps 400000] [--pretrained] [--suite standard]
                         [--seed 0] [--out runs/demo]

1. Unless ``--pretrained``: trains PPO with the shipped hyperparameters
   (``train/hyperparams/ppo.yml``) for ``--timesteps`` steps into ``OUT/train`` (about
   2 minutes per 400,000 steps on 2 CPU cores; progress bar, checkpoints).
2. Evaluates the policy just trained, the shipped one (``agents.load_pretrained("ppo")``)
   and the baselines (slip tracking, rule-based ABS, full pressure) on ``--suite``, into
   ``OUT/evaluation`` (``results.csv``, ``summary.md``, ``distance_ratio.png``, one trace
   figure per scenario), and prints the table.
"""

from __future__ import annotations

import time
from pathlib import Path

from agents.pretrained import pretrained_names

from .evaluate import PRETRAINED_PREFIX, evaluate
from .train import train

BASELINES = ("slip_tracking", "rule_based", "full_pressure")
DEMO_TIMESTEPS = 400_000


def demo(out: Path, timesteps: int = DEMO_TIMESTEPS, pretrained: bool = False,
         suite: str = "standard", seed: int = 0) -> list[dict]:
    """Run the demo (module docstring); returns the evaluation rows."""
    policies = []
    if not pretrained:
        start = time.perf_counter()
        print(f"training PPO for {timesteps:,} steps into {out / 'train'}")
        final = train("ppo", seed=seed, timesteps=timesteps, out=out / "train",
                      eval_freq=max(timesteps // 4, 1), checkpoint_freq=max(timesteps // 4, 1),
                      overwrite=True)
        print(f"trained in {time.perf_counter() - start:.0f} s")
        policies.append(str(final))
    policies += [PRETRAINED_PREFIX + name for name in pretrained_names()]
    policies += list(BASELINES)
    print(f"evaluating {', '.join(policies)} on the {suite!r} suite")
    rows = evaluate(policies, suite, out / "evaluation", seed=seed)
    print(f"results, plots and traces: {out / 'evaluation'}")
    return rows
