"""DAgger: teach a network to fly as a teacher policy does, on the states it reaches itself.

Behaviour cloning alone (regressing the network on the teacher's own episodes) fails in a
crowd: the network's small errors take it to states the teacher never visits, and there
it has nothing to imitate (docs/RL.md, "Distilled policies"). DAgger (Ross, Gordon and
Bagnell, 2011) flies each iteration's episodes with a mixture, the teacher with
probability ``beta`` per episode and the network otherwise, labels every visited state
with the teacher's action, and refits the network on everything gathered so far.

The teacher is any :class:`dwenv.policy.Policy` (a residual model, a scripted planner);
the student is an SB3 ``ActorCriticPolicy`` whose mean action is fitted by least squares,
so the result is a plain SB3 PPO model that ``SB3Policy`` flies. This module holds the
two steps (:func:`collect`, :func:`fit_actor`); :mod:`dwenv.distillation` runs them as a
resumable job.
"""

from __future__ import annotations

import math

import numpy as np

from dwenv.core import engine
from dwenv.core.observation import obs_dim, observe
from dwenv.evaluation import no_reward


def collect(teacher, student, config, episodes: int, seed: int, beta: float,
            every: int = 4, obs_config=None, batch_size: int = 20):
    """Fly ``episodes`` episodes and label the states they visit with the teacher's actions.

    Args:
        teacher: The policy whose actions are the labels (:class:`dwenv.policy.Policy`).
        student: The policy flown when the teacher is not (``None``: the teacher flies
            every episode, as ``beta = 1``).
        config: The env config flown. Its ``terminate_on_collision`` decides whether an
            episode goes on after a collision (more states near conflicts) or ends.
        episodes: Episodes flown; episode ``k`` is drawn from ``default_rng(seed + k)``.
        seed: First episode seed.
        beta: Probability that the teacher flies an episode (drawn once per episode from
            ``default_rng(seed)``), in [0, 1].
        every: Record every ``every``-th control step of each live episode (consecutive
            steps are nearly the same state).
        obs_config: The config the student observes with (its ``n_neighbors`` and
            ``neighbor_metric``); ``None``: ``config``.
        batch_size: Episodes flown at once.

    Returns:
        ``(obs, actions, flown_by_student)``: ``(M, D)`` float32 student observations,
        ``(M, 3)`` float32 teacher actions, and for each episode flown by the student
        whether it succeeded (a list of bools).
    """
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta = {beta!r}: must be in [0, 1]")
    for name, value in (("episodes", episodes), ("every", every), ("batch_size", batch_size)):
        if not (isinstance(value, int) and value >= 1):
            raise ValueError(f"{name} = {value!r}: must be an integer >= 1")
    obs_config = config if obs_config is None else obs_config
    teacher_flies = np.random.default_rng(seed).random(episodes) < beta
    if student is None:
        teacher_flies[:] = True
    xs, ys, outcomes = [], [], []
    for first in range(0, episodes, batch_size):
        ks = np.arange(first, min(episodes, first + batch_size))
        state = engine.reset(config, [np.random.default_rng(seed + int(k)) for k in ks])
        by_teacher = teacher_flies[ks]
        teacher.reset(config, state)
        if not by_teacher.all():
            student.reset(config, state)
        while not state.done.all():
            label = teacher.act(config, state)
            if by_teacher.all():
                flown = label
            else:
                flown = np.where(by_teacher[:, None, None], label, student.act(config, state))
            live = ~state.done & (state.steps % every == 0)
            if live.any():
                obs = observe(obs_config, state)
                xs.append(obs[live].reshape(-1, obs.shape[-1]).astype(np.float32))
                ys.append(label[live].reshape(-1, 3).astype(np.float32))
            state, _, _ = engine.step(config, state, flown, reward_fn=no_reward)
        outcomes += [bool(s) for s, t in zip(state.success, by_teacher, strict=True) if not t]
    obs = np.concatenate(xs) if xs else np.zeros((0, obs_dim(obs_config)), np.float32)
    act = np.concatenate(ys) if ys else np.zeros((0, 3), np.float32)
    return obs, act, outcomes


def standardizer(obs: np.ndarray):
    """``(mean, std)`` lists of ``obs``'s columns for :class:`dwenv.extractors.Standardize`
    (a std of 0, a feature that never varies, reads as 1)."""
    mean = obs.mean(axis=0, dtype=np.float64)
    std = obs.std(axis=0, dtype=np.float64)
    return mean.tolist(), np.where(std > 1e-6, std, 1.0).tolist()


def actor_mean(policy, obs):
    """The SB3 policy's mean action (before any clipping) for a float tensor of
    observations: what ``predict(deterministic=True)`` returns for a Gaussian policy."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def contact_weights(obs: np.ndarray, n_neighbors: int, radius: float,
                    weight: float, size: bool = False) -> np.ndarray:
    """Per-row sampling weights: ``weight`` for the rows whose nearest observed neighbour
    (a valid one, by its ``rel_x, rel_y, rel_z``) is within ``radius`` m, 1 for the rest.

    ``obs`` is ``(rows, obs_dim)`` in the layout of :func:`dwenv.core.observation.observe`
    (12 own features, then 8 per neighbour, ``valid`` the eighth; 13 and 9 with ``size``,
    ``EnvConfig.observe_size``)."""
    if not (radius > 0 and weight > 0):
        raise ValueError(f"radius = {radius!r} and weight = {weight!r} must both be > 0")
    own_w, slot_w = 12 + size, 8 + size
    want = own_w + slot_w * n_neighbors
    if obs.ndim != 2 or obs.shape[1] != want:
        raise ValueError(f"obs has shape {obs.shape}: expected (rows, {want}) for "
                         f"{n_neighbors} neighbours")
    w = np.ones(len(obs))
    if n_neighbors == 0:
        return w
    nb = obs[:, own_w:].reshape(len(obs), n_neighbors, slot_w)
    d2 = np.einsum("rka,rka->rk", nb[..., :3], nb[..., :3], dtype=np.float64)
    near = ((d2 <= radius * radius) & (nb[..., 7] > 0)).any(axis=1)
    w[near] = weight
    return w


def learning_rate_at(step: int, updates: int, learning_rate: float, schedule: str) -> float:
    """The fit's learning rate at update ``step`` of ``updates``: ``"constant"``, or
    ``"cosine"``, ``learning_rate * (1 + cos(pi * step / updates)) / 2`` (half a period,
    from the full rate at the first update towards 0 at the last)."""
    if schedule == "constant":
        return learning_rate
    if schedule == "cosine":
        return learning_rate * 0.5 * (1.0 + math.cos(math.pi * step / updates))
    raise ValueError(f"schedule = {schedule!r}: must be 'constant' or 'cosine'")


def fit_actor(policy, obs: np.ndarray, actions: np.ndarray, updates: int, seed: int,
              batch_size: int = 1024, learning_rate: float = 1e-3,
              weights: np.ndarray | None = None, schedule: str = "constant") -> float:
    """Fit ``policy``'s mean action to ``actions`` by least squares: ``updates`` Adam steps
    on minibatches drawn (with replacement) from ``seed``, so the cost of a fit does not
    grow with the rows gathered; the value network and the log-std are left alone.

    ``weights`` (one per row, >= 0, not all 0): rows are drawn with these relative
    probabilities (e.g. :func:`contact_weights`) instead of uniformly. ``schedule``:
    ``"constant"`` keeps ``learning_rate``; ``"cosine"`` lowers it from ``learning_rate``
    towards 0 over the ``updates`` (update ``t`` at :func:`learning_rate_at` ``(t, ...)``).

    Returns the mean squared error over the last tenth of the updates (of the rows drawn).
    """
    import torch

    if len(obs) != len(actions) or len(obs) == 0:
        raise ValueError(f"obs ({len(obs)} rows) and actions ({len(actions)} rows) must be "
                         "the same non-zero length")
    cum = None
    if weights is not None:
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (len(obs),) or not np.all(np.isfinite(weights)) or \
                weights.min() < 0 or weights.sum() <= 0:
            raise ValueError(f"weights (shape {weights.shape}) must be one finite value >= 0 "
                             f"per row ({len(obs)}), not all 0")
        cum = torch.from_numpy(np.cumsum(weights))
    params = [*policy.pi_features_extractor.parameters(),
              *policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    params = list({id(p): p for p in params}.values())  # a shared extractor appears once
    optimizer = torch.optim.Adam(params, lr=learning_rate)
    learning_rate_at(0, updates, learning_rate, schedule)  # a bad schedule is named here
    x = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))
    y = torch.from_numpy(np.ascontiguousarray(actions, dtype=np.float32))
    gen = torch.Generator().manual_seed(int(seed))
    policy.set_training_mode(True)
    tail = max(1, updates // 10)
    loss_sum = 0.0
    for step in range(updates):
        if cum is None:
            idx = torch.randint(len(x), (batch_size,), generator=gen)
        else:  # inverse-CDF draws: any number of rows (torch.multinomial stops at 2^24)
            u = torch.rand(batch_size, generator=gen, dtype=torch.float64) * cum[-1]
            idx = torch.searchsorted(cum, u, right=True).clamp_(max=len(x) - 1)
        loss = ((actor_mean(policy, x[idx]) - y[idx]) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        for group in optimizer.param_groups:
            group["lr"] = learning_rate_at(step, updates, learning_rate, schedule)
        optimizer.step()
        if step >= updates - tail:
            loss_sum += loss.item()
    policy.set_training_mode(False)
    return loss_sum / tail
