"""The pieces of H-MAPPO-LSTM that tests check on their own (training/train.py uses them):
masked multi-head distributions, GAE over uneven decision intervals, sequence chunking, the PPO
losses and ValueNorm. Paper §4.1 (heads), §4.3 and Algorithm A1 (GAE, PPO), §5.2 (normalisation).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from uav_node import ua as UA


# ---------------------------------------------------------------------------------- masked heads
class Heads:
    """A level's action heads laid side by side in its logits (the `heads` of firefight/levels/obs_spec.py),
    viewed as (n, H, widest) with padding, so every head is sampled and scored at once.

    A head applies when its mask has any valid entry; the UA's source head applies only with the
    macro-action goto_water (paper §4.1: "the source-head log-probability only when navigation to
    water is selected"). The joint log-probability is the sum over the applicable heads; an action
    is -1 on a head that does not apply."""

    def __init__(self, level: str, heads: list):
        sizes = [int(n) for _, n in heads]
        self.level, self.sizes, self.count, self.widest = level, sizes, len(sizes), max(sizes)
        index = torch.zeros(self.count, self.widest, dtype=torch.long)
        pad = torch.ones(self.count, self.widest, dtype=torch.bool)
        start = 0
        for k, n in enumerate(sizes):
            index[k, :n] = torch.arange(start, start + n)
            pad[k, :n] = False
            start += n
        self.index, self.pad = index, pad
        # (head, parent head, parent action): the head applies only when the parent took that action
        self.condition = (1, 0, UA.H_GOTO_WATER) if level == "ua" else None

    def view(self, logits: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
        """(..., A) -> log-probabilities (..., H, widest) and the per-head mask (..., H, widest)."""
        m = mask[..., self.index] & ~self.pad
        z = logits[..., self.index].masked_fill(~m, -1e9)
        return torch.log_softmax(z, -1), m

    def applies(self, head_mask: Tensor, actions: Tensor) -> Tensor:
        """(..., H) bool: which heads count, given the (sampled) actions."""
        applies = head_mask.any(-1)
        if self.condition is not None:
            k, parent, value = self.condition
            applies = applies.clone()
            applies[..., k] &= actions[..., parent] == value
        return applies

    def has_choice(self, mask) -> np.ndarray:
        """(n, A) bool numpy -> (n,) whether any head offers two or more actions."""
        m = torch.as_tensor(mask)[..., self.index] & ~self.pad
        return (m.sum(-1) >= 2).any(-1).numpy()

    def sample(self, logits: Tensor, mask: Tensor, greedy: bool = False, generator=None) -> tuple[Tensor, Tensor]:
        """(n, A) -> actions (n, H) long (-1 where a head does not apply) and joint log-prob (n,).
        A masked entry has probability exactly 0 (exp(-1e9) underflows), so it is never drawn."""
        logp, m = self.view(logits, mask)
        if greedy:
            actions = logp.argmax(-1)
        else:
            flat = logp.exp().reshape(-1, self.widest)
            actions = torch.multinomial(flat, 1, generator=generator).reshape(logp.shape[:-1])
        applies = self.applies(m, actions)
        picked = logp.gather(-1, actions[..., None])[..., 0]
        joint = (picked * applies).sum(-1)
        return torch.where(applies, actions, torch.full_like(actions, -1)), joint

    def rule_actions(self, logits: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """A scripted rule's actions (n, H) from its logits (0 on its pick, -1e9 elsewhere; hierarchy/
        runner.py::ScriptedPolicy): the pick on every head where it picked a feasible entry, else -1
        (the rule has nothing there, or the head does not apply)."""
        z, m = torch.as_tensor(logits)[..., self.index], torch.as_tensor(mask)[..., self.index] & ~self.pad
        picked = (z > -1e8) & m
        actions = torch.where(picked.any(-1), picked.float().argmax(-1), -1)
        if self.condition is not None:  # the conditional head counts only after its parent's action
            k, parent, value = self.condition
            actions[..., k] = torch.where(actions[..., parent] == value, actions[..., k], -1)
        return actions.numpy()

    def log_prob_entropy(self, logits: Tensor, mask: Tensor, actions: Tensor) -> tuple[Tensor, Tensor]:
        """Joint log-prob of stored actions (..., H) and the joint entropy (the conditional head's
        entropy weighted by the probability that it applies)."""
        logp, m = self.view(logits, mask)
        applies = actions >= 0
        picked = logp.gather(-1, actions.clamp(min=0)[..., None])[..., 0]
        joint = (picked * applies).sum(-1)
        p = logp.exp()
        head_entropy = -(p * logp).masked_fill(~m, 0.0).sum(-1)  # (..., H)
        weight = m.any(-1).to(logp.dtype)
        if self.condition is not None:
            k, parent, value = self.condition
            column = torch.arange(self.count) == k
            weight = torch.where(column, weight * p[..., parent, value, None], weight)
        return joint, (head_entropy * weight).sum(-1)


# ---------------------------------------------------------------------------------- GAE
def gae(reward, elapsed, value, next_value, terminated, continues, gamma: float, lam: float):
    """Per-level GAE over decisions with uneven intervals (paper §4.3; docs/training.md), on entries
    laid out track after track in time order:

        discount_i = gamma ** elapsed_i                  (steps until the next decision)
        delta_i    = reward_i + discount_i * (1 - terminated_i) * next_value_i - value_i
        A_i        = delta_i + discount_i * lam * continues_i * A_{i+1}

    `reward_i` is the level reward summed over the interval, `next_value_i` the value of the track's
    next decision, or at an episode's time limit / a rollout's end the bootstrap value of that
    state; `continues_i` says entry i+1 is that next decision (same track, same episode, this
    rollout). Lambda decays per decision. Returns (advantages, returns = advantages + values)."""
    reward, value, next_value = (np.asarray(x, np.float64) for x in (reward, value, next_value))
    discount = gamma ** np.asarray(elapsed, np.float64)
    not_term = 1.0 - np.asarray(terminated, np.float64)
    cont = np.asarray(continues, np.float64)
    delta = reward + discount * not_term * next_value - value
    adv = np.zeros_like(delta)
    carry = 0.0
    for i in range(len(delta) - 1, -1, -1):
        carry = delta[i] + discount[i] * lam * cont[i] * carry
        adv[i] = carry
    return adv, adv + value


# ---------------------------------------------------------------------------------- sequences
def chunk_positions(track: np.ndarray, starts_chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entries in time order within each track (tracks contiguous) -> (chunk id, position in chunk).
    A chunk starts at a track's first entry and wherever `starts_chunk` is set (an episode's first
    decision, or `seq_len` decisions after the last start), so no chunk spans a reset."""
    new = np.ones(len(track), bool)
    new[1:] = (track[1:] != track[:-1]) | starts_chunk[1:]
    chunk = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    return chunk, np.arange(len(track)) - first[chunk]


# ---------------------------------------------------------------------------------- losses
def ppo_policy_loss(logp: Tensor, logp_old: Tensor, adv: Tensor, valid: Tensor, clip: float):
    """PPO's clipped surrogate (paper Algorithm A1 line 48) over valid entries; returns the loss,
    the clip fraction and the approximate KL (the (r - 1) - log r estimator)."""
    log_ratio = logp - logp_old
    ratio = log_ratio.exp()
    surrogate = torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv)
    n = valid.sum().clamp(min=1)
    loss = -(surrogate * valid).sum() / n
    with torch.no_grad():
        clip_frac = (((ratio - 1).abs() > clip).float() * valid).sum() / n
        approx_kl = (((ratio - 1) - log_ratio) * valid).sum() / n
    return loss, clip_frac, approx_kl


def normalise_advantages(adv: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Mean 0, std 1 over the valid entries only (padding never shifts the statistics)."""
    v = adv[valid]
    return np.where(valid, (adv - v.mean()) / (v.std() + 1e-8), 0.0)


def local_moments(x: np.ndarray) -> tuple[int, float, float]:
    if x.size == 0:
        return 0, 0.0, 0.0
    return x.size, float(x.mean()), float((x ** 2).mean())


class ValueNorm:
    """Running mean and variance of a level's value targets (MAPPO's ValueNorm, debiased EMA,
    beta 0.99999): the critic predicts normalised values, so each level's value loss is O(1) even
    when its returns are O(100) or a runaway episode's CCA return is far larger."""

    def __init__(self, beta: float = 0.99999, eps: float = 1e-5):
        self.beta, self.eps = beta, eps
        self.mean = self.mean_sq = self.debias = 0.0

    def update(self, x: np.ndarray, moments=None) -> None:
        """One step towards the targets `x`. `moments(x) -> (count, mean, mean of squares)`, by
        default those of `x`; the trainer's workers pass theirs over all workers' targets, so every
        worker keeps the same statistics."""
        count, mean, mean_sq = (moments or local_moments)(np.asarray(x, np.float64))
        if count == 0:
            return
        self.mean = self.beta * self.mean + (1 - self.beta) * mean
        self.mean_sq = self.beta * self.mean_sq + (1 - self.beta) * mean_sq
        self.debias = self.beta * self.debias + (1 - self.beta)

    def stats(self) -> tuple[float, float]:
        d = max(self.debias, self.eps)
        mean, mean_sq = self.mean / d, self.mean_sq / d
        return mean, float(np.sqrt(max(mean_sq - mean ** 2, 1e-2)))

    def normalise(self, x):
        mean, std = self.stats()
        return (x - mean) / std

    def denormalise(self, x):
        mean, std = self.stats()
        return x * std + mean

    def state_dict(self) -> dict:
        return {"mean": self.mean, "mean_sq": self.mean_sq, "debias": self.debias}

    def load_state_dict(self, d: dict) -> None:
        self.mean, self.mean_sq, self.debias = d["mean"], d["mean_sq"], d["debias"]


def explained_variance(pred: np.ndarray, target: np.ndarray) -> float:
    var = np.var(target)
    return float("nan") if var == 0 else float(1 - np.var(target - pred) / var)
