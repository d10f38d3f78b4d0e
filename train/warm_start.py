"""Warm start: fit a fresh PPO policy to a classical controller before reinforcement.

The controller (by default the slip-tracking baseline) brakes the training groups through
the same agent interface as the agent, so that the states it visits are the agent's; its
action in the network's action space is the adapter's
(:meth:`agents.adapters.Adapter.expert`): for rate actions the controller's pressure as a
rate,

    u_expert = clip((P_controller - P_applied) / (max_step * p_max), -1, 1),

for residual actions the nudge towards ``peak_tracking_oracle``'s true best slip (or 0:
``peak_seeking``). Then, by plain regression on what was recorded,

* the actor's mean action is fitted to ``u_expert`` (mean squared error), and
* the critic to the discounted return of the recorded rewards (episodes cut by the end of
  the recording are dropped for their last ``horizon`` steps, where the missing tail
  would bias the return by more than ``gamma**horizon``).

PPO then starts from the baseline's behaviour and a value function that knows it,
instead of from a random policy whose first stops lock the wheel or barely brake. On the
valves the residual is discrete: the expert's class is ``rint(u) + 1`` and the actor's
logits are fitted by cross-entropy against it, smoothed (``smoothing``: the share spread
evenly over the three classes), so that PPO still explores from the expert.
"""

from __future__ import annotations

import numpy as np

from agents.adapters import check_number
from agents.interface_vec_env import InterfaceVecEnv

from . import progress


def record_expert(groups_env, interface, controller: str, steps: int):
    """Run ``controller`` on the raw VecEnv ``groups_env`` through ``interface`` (an
    :class:`agents.interfaces.AgentInterface`); returns the agent's observations, the
    expert's actions, rewards and dones, each (T, N)."""
    env = InterfaceVecEnv(groups_env, interface)
    expert = env.adapter.expert(controller, groups_env)
    seen = env.reset()
    obs_log, act_log, rew_log, done_log = [], [], [], []
    dones = np.ones(env.num_envs, dtype=bool)
    progress.say(f"warm start: recording {controller} for {steps:,} periods on "
                 f"{env.num_envs} cars")
    with progress.bar(steps, "warm start, recording", "period") as bar:
        for _ in range(steps):
            action = expert(env.raw_observation, dones)
            obs_log.append(seen)
            act_log.append(action[:, 0])
            seen, rewards, dones, _ = env.step(action)
            rew_log.append(rewards)
            done_log.append(dones)
            bar.update()
    return np.stack(obs_log), np.stack(act_log), np.stack(rew_log), np.stack(done_log)


def discounted_returns(rewards: np.ndarray, dones: np.ndarray, gamma: float,
                       horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Returns ``G_t = r_t + gamma*G_(t+1)`` (reset where an episode ended) of arrays
    (T, N), and the mask of the steps whose return is complete enough to fit: every step
    of an episode that ended within the recording, and the others but their last
    ``horizon`` steps."""
    T = rewards.shape[0]
    ret = np.zeros_like(rewards, dtype=np.float64)
    acc = np.zeros(rewards.shape[1])
    for t in range(T - 1, -1, -1):
        acc = rewards[t] + gamma * acc * (~dones[t])
        ret[t] = acc
    ended_after = np.zeros_like(dones)  # an episode end lies at or after t
    seen_end = np.zeros(rewards.shape[1], dtype=bool)
    for t in range(T - 1, -1, -1):
        seen_end |= dones[t]
        ended_after[t] = seen_end
    mask = ended_after.copy()
    mask[: max(T - horizon, 0)] = True
    return ret, mask


def fit_policy(model, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray,
               mask: np.ndarray, epochs: int = 10, batch_size: int = 2048,
               learning_rate: float = 1e-3, seed: int = 0, smoothing: float = 0.3) -> dict:
    """Regress the actor's mean on ``actions`` (or, for a discrete action space, fit its
    logits by cross-entropy with label smoothing ``smoothing``) and the critic on
    ``returns`` (masked); returns the final errors (``actor_mse`` or ``actor_mismatch``,
    the share of samples whose most likely class is not the expert's; ``critic_mse``)."""
    import torch as th
    from gymnasium import spaces

    policy = model.policy
    discrete = isinstance(model.action_space, spaces.Discrete)
    x = th.as_tensor(obs.reshape(-1, obs.shape[-1]), dtype=th.float32)
    if discrete:
        u = th.as_tensor(actions.reshape(-1), dtype=th.long)

        def actor_loss(logits, target):
            return th.nn.functional.cross_entropy(logits, target, label_smoothing=smoothing)
    else:
        u = th.as_tensor(actions.reshape(-1, 1), dtype=th.float32)

        def actor_loss(mean, target):
            return th.mean((mean - target) ** 2)
    g = th.as_tensor(returns.reshape(-1, 1), dtype=th.float32)
    m = th.as_tensor(mask.reshape(-1), dtype=th.bool)
    params = [p for n, p in policy.named_parameters() if n != "log_std"]
    optimizer = th.optim.Adam(params, lr=learning_rate)
    rng = np.random.default_rng(seed)
    progress.say(f"warm start: fitting the actor and critic to {x.shape[0]:,} samples "
                 f"({epochs} epoch{'s' if epochs != 1 else ''})")
    for _ in progress.bar_over(range(epochs), "warm start, fitting", "epoch"):
        order = th.as_tensor(rng.permutation(x.shape[0]))
        for start in range(0, x.shape[0], batch_size):
            idx = order[start : start + batch_size]
            features = policy.extract_features(x[idx], policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
            value = policy.predict_values(x[idx])
            keep = m[idx]
            loss = actor_loss(mean, u[idx])
            if keep.any():
                loss = loss + th.mean((value[keep] - g[idx][keep]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with th.no_grad():
        features = policy.extract_features(x, policy.pi_features_extractor)
        mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
        value = policy.predict_values(x)
        actor = ({"actor_mismatch": float(th.mean((mean.argmax(dim=1) != u).float()))}
                 if discrete else {"actor_mse": float(th.mean((mean - u) ** 2))})
        return {**actor, "critic_mse": float(th.mean((value[m] - g[m]) ** 2)),
                "samples": int(x.shape[0])}


def warm_start(model, groups_env, interface,
               controller: str = "slip_tracking", steps: int = 2000, epochs: int = 10,
               seed: int = 0, smoothing: float = 0.3) -> dict:
    """Record ``controller`` for ``steps`` periods and fit ``model`` to it (module doc;
    ``smoothing``: the label smoothing of discrete actions, in [0, 1))."""
    smoothing = check_number("warm_start smoothing", smoothing, lambda x: 0 <= x < 1,
                             "a number in [0, 1)")
    obs, actions, rewards, dones = record_expert(groups_env, interface, controller, steps)
    horizon = int(np.ceil(np.log(1e-2) / np.log(model.gamma)))
    returns, mask = discounted_returns(rewards, dones, model.gamma, horizon)
    return fit_policy(model, obs, actions, returns, mask, epochs=epochs, seed=seed,
                      smoothing=smoothing)
