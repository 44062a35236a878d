"""H-MAPPO-LSTM training, plain PyTorch (paper §4, Algorithm A1). Read top to bottom:

    python training/train.py --config training/configs/hmappo.yaml --out RUN_DIR [--resume]

1. Collect a rollout of `rollout_steps` simulation steps from `num_envs` environments
   (firefight/runtime/vec_env.py). Each level's agents act at their own decision steps (CCA every 6,
   BAs every 2, UAs every step, plus events); a decision is one transition of its agent's track,
   closed at the agent's next decision with the level reward summed over the interval and the
   elapsed steps (discount gamma ** elapsed). Null rows (nothing feasible: a failed UAV under
   repair, a BA with nothing to assign) are no samples and leave the recurrent state as it is.
   An episode's end closes every open transition: terminated -> no bootstrap, time limit ->
   bootstrapped with the critic's value of the final state; the rollout's end is bootstrapped
   the same way. Recurrent states are reset at episode ends and stored at each sequence start.
2. Per level, GAE over each track (training/ppo.py::gae), returns = A + V; ValueNorm.
3. Tracks cut into sequences of `seq_len` decisions (never across an episode start), padded.
4. `epochs` passes, each of `num_minibatches` mini-batches of sequences drawn with probability
   proportional to their mean |advantage| (current rollout only); per level, PPO clip loss with
   entropy bonus on the actor optimiser, MSE on the normalised value target on the critic
   optimiser, grad-norm clip, cosine lr.
5. Old (behaviour) policy: hard copy, or the paper's soft update tau.
6. Log (CSV, optional TensorBoard), validate on seeds 10000+ every N updates, checkpoint.

Workers (`workers: 2`, one process per core): each collects its share of the environments and
computes its gradients on its own rollout; every gradient step averages the gradients over the
workers (and the ValueNorm statistics, and the statistics logged), so all hold the same weights:
synchronous data parallelism, as DD-PPO, over torch.distributed's gloo on loopback. Worker 0 logs,
checkpoints (every worker's collector) and exports; the validation seeds are split between them.

Critic (docs/training.md): a trunk (FC, LSTM) on the paper's 367 global vector
(firefight/runtime/centralised.py, built once per environment step), run once per environment at each step
where the level decides, and a head giving each agent its value through its id (the BA and UA
rewards are per agent). So its recurrent state is the environment's, and its sequences are each
environment's track of critic steps, every agent's target at its own step. The id rather than the
agent's own observation, because a time-limit or rollout-end bootstrap then needs only the final
global state, which the environment reports, so every bootstrap is exact.

Where each stage lives: models (training/models.py: the networks, their optimisers, the levels and
scenario), collection and validation (training/rollout.py: the one rollout loop), the workers
(training/team.py); sequences, the update and the loop here, in that order.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import math
import pickle
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch
import yaml

from firefight.policies import ScriptedPolicy
from firefight.training.config import TrainConfig, TrainConfigError, load_config, parse_overrides, to_dict
from firefight.training.export import export_run, git_commit
from firefight.training.models import LevelModels, build_models, levels_for, scenario_for
from firefight.training.ppo import (chunk_positions, explained_variance, gae, normalise_advantages,
                                    ppo_policy_loss)
from firefight.training.rollout import Collector, validate
from firefight.training.team import SOLO, Team, run_team, worker_seed


# ====================================================================================== sequences
@dataclass
class Sequences:
    """One level's rollout as padded sequences of `seq_len` decisions: the actors' (n_seq, L, ...),
    one per piece of an agent's track; the critic's (`critic_*`, n_critic_seq, L, ...), one per
    piece of an environment's track of critic steps, every agent's value target at its own step."""
    obs: np.ndarray
    mask: np.ndarray
    action: np.ndarray            # -1: padding, or a head that does not apply
    teacher: np.ndarray           # the scripted teacher's action (kickstarting), -1: none
    logp_old: np.ndarray          # the behaviour policy's log-prob of the action
    valid: np.ndarray             # not padding
    choice: np.ndarray            # valid, with a choice (a single feasible action has log-prob 0: no sample)
    value_old: np.ndarray         # the value collected (denormalised)
    returns: np.ndarray           # GAE return, A + V
    adv_raw: np.ndarray           # GAE advantage
    adv: np.ndarray               # normalised over the choices
    agent: np.ndarray             # (n_seq,) whose track
    episode_first: np.ndarray     # the agent's first decision of its episode
    actor_h: torch.Tensor         # (n_seq, layers, hidden): the actor's state at the sequence start
    actor_c: torch.Tensor
    priority: np.ndarray          # (n_seq,) mean |advantage|: the mini-batch draw's weight
    critic_table_index: np.ndarray  # (n_critic_seq, L): rows of the critic-input table
    critic_target: np.ndarray     # (n_critic_seq, L, n_agents): normalised return
    critic_valid: np.ndarray      # (n_critic_seq, L, n_agents): an agent's target at that step
    critic_value_old: np.ndarray  # (n_critic_seq, L, n_agents): as collected (normalised)
    critic_h: torch.Tensor        # (n_critic_seq, n_critics, layers, hidden) at the sequence start
    critic_c: torch.Tensor
    critic_priority: np.ndarray   # (n_critic_seq,) mean |advantage| of its decisions

    def tensors(self) -> Sequences:
        """The same sequences as torch tensors (sharing memory)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return Sequences(**{k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in values.items()})


def make_sequences(tr: dict, cfg: TrainConfig, m: LevelModels, reward_clip: float | None,
                   team: Team = SOLO) -> Sequences | None:
    """GAE per track (steps 2-3 of the docstring), then the tracks cut into padded sequences; the
    critic's each environment's track of critic steps cut the same way."""
    n = len(tr["env"])
    if n == 0:
        if m.value_norm:
            m.value_norm.update(np.zeros(0), team.moments)  # the other workers' targets still count
        return None
    track = tr["env"] * m.n_agents + tr["agent"]
    order = np.argsort(track, kind="stable")  # each track's decisions in time order, tracks contiguous
    reward = tr["reward"][order]
    if reward_clip:
        cap = reward_clip * tr["elapsed"][order]
        reward = np.clip(reward, -cap, cap)
    adv, ret = gae(reward, tr["elapsed"][order], tr["value"][order], tr["next_value"][order],
                   tr["terminated"][order], tr["continues"][order], cfg.gamma, cfg.gae_lambda)
    if m.value_norm:
        m.value_norm.update(ret, team.moments)

    # the actors' sequences
    chunk, pos = chunk_positions(track[order], tr["starts"][order])
    n_seq, L = int(chunk.max()) + 1, cfg.seq_len
    if pos.max() >= L:
        raise AssertionError("a sequence longer than seq_len: sequence starts were not stored every seq_len")

    def padded(x, fill=0, sorted_already=False):
        """(n, ...) in buffer order (or already in track order: GAE's outputs) -> (n_seq, L, ...)."""
        out = np.full((n_seq, L, *x.shape[1:]), fill, x.dtype)
        out[chunk, pos] = x if sorted_already else x[order]
        return out

    valid = padded(np.ones(n, bool), False)
    choice = padded(m.heads.has_choice(tr["mask"]), False)
    adv_raw = padded(adv, sorted_already=True)
    first = np.flatnonzero(pos == 0)  # the sorted position of each sequence's first decision
    actor_h, actor_c = _stored_states(tr, order[first], "")

    # the critic's sequences
    cr = tr["critic"]
    corder = np.argsort(cr["env"], kind="stable")  # each environment's critic steps in time order
    cchunk, cpos = chunk_positions(cr["env"][corder], cr["starts"][corder])
    n_cseq = int(cchunk.max()) + 1
    if cpos.max() >= L:
        raise AssertionError("a critic sequence longer than seq_len")
    sorted_at = np.empty(len(corder), np.int64)
    sorted_at[corder] = np.arange(len(corder))
    k = sorted_at[tr["critic_step"][order]]  # each decision's critic step, in track order
    cs, cp, agent = cchunk[k], cpos[k], tr["agent"][order]
    table_index = np.zeros((n_cseq, L), np.int64)
    table_index[cchunk, cpos] = cr["table_row"][corder]
    target = np.zeros((n_cseq, L, m.n_agents), np.float32)
    target[cs, cp, agent] = m.value_norm.normalise(ret) if m.value_norm else ret
    value_old = np.zeros((n_cseq, L, m.n_agents), np.float32)
    value_old[cs, cp, agent] = tr["value_norm"][order]
    target_valid = np.zeros((n_cseq, L, m.n_agents), bool)
    target_valid[cs, cp, agent] = True
    critic_h, critic_c = _stored_states(cr, corder[cpos == 0], "critic ")

    return Sequences(
        obs=padded(tr["obs"]), mask=padded(tr["mask"], False), action=padded(tr["action"], -1),
        teacher=padded(tr["teacher"], -1), logp_old=padded(tr["logp"]), valid=valid, choice=choice,
        value_old=padded(tr["value"]), returns=padded(ret, sorted_already=True), adv_raw=adv_raw,
        adv=normalise_advantages(adv_raw, choice), agent=agent[first], episode_first=padded(tr["first"], False),
        actor_h=actor_h, actor_c=actor_c, priority=np.abs(adv_raw).sum(1) / valid.sum(1),
        critic_table_index=table_index, critic_target=target, critic_valid=target_valid,
        critic_value_old=value_old, critic_h=critic_h, critic_c=critic_c,
        critic_priority=np.bincount(cs, np.abs(adv), n_cseq) / np.bincount(cs, minlength=n_cseq))


def _stored_states(part: dict, rows: np.ndarray, what: str) -> list:
    """The recurrent states a rollout buffer stored at the sequence starts `rows` (its entry
    indices), in that order."""
    where = np.full(len(part["env"]), -1, np.int64)
    where[part["state_index"]] = np.arange(len(part["state_index"]))
    pick = where[rows]
    if (pick < 0).any():
        raise AssertionError(f"a {what}sequence start without a stored recurrent state")
    return [s[torch.from_numpy(pick)] for s in part["states"]]


# ====================================================================================== update
def kickstart_at(cfg: TrainConfig, update: int) -> float:
    """The kickstarting weight at an update: kickstart_coef falling linearly to 0 over kickstart_updates."""
    return cfg.kickstart_coef * max(0.0, 1.0 - update / cfg.kickstart_updates) if cfg.kickstart_updates else 0.0


def cosine_at(cfg: TrainConfig, update: int, start: float, final: float) -> float:
    """Cosine from `start` to `final` over total_updates: the lr (paper §5.2), and the entropy
    coefficient when `entropy_final` is set."""
    return final + 0.5 * (start - final) * (1 + math.cos(math.pi * min(update, cfg.total_updates) / cfg.total_updates))


def lr_at(cfg: TrainConfig, update: int, start: float) -> float:
    return cosine_at(cfg, update, start, cfg.lr_final)


def entropy_at(cfg: TrainConfig, update: int) -> float:
    final = cfg.entropy_coef if cfg.entropy_final is None else cfg.entropy_final
    return cosine_at(cfg, update, cfg.entropy_coef, final)


def update_level(m: LevelModels, seq: Sequences | None, table: torch.Tensor, cfg: TrainConfig,
                 generator: torch.Generator, team: Team = SOLO, kick: float = 0.0,
                 entropy_coef: float | None = None) -> dict:
    """`epochs` x `num_minibatches` PPO steps on one level's sequences (step 4); returns mean
    statistics. A worker with no sequences of the level (`seq` None) still takes every step with
    the others' averaged gradients, so the workers' weights stay the same. `kick` > 0 adds that
    weight of the cross-entropy to the teacher's stored actions (kickstarting); `entropy_coef` is
    the update's (entropy_at), cfg.entropy_coef when not given."""
    entropy_coef = cfg.entropy_coef if entropy_coef is None else entropy_coef
    logs = {"policy_loss": [], "value_loss": [], "entropy": [], "clip_frac": [], "approx_kl": []}
    if kick:
        logs.update(kickstart_loss=[], teacher_agreement=[])
    if seq is not None:
        t = seq.tensors()
        per_batch = max(1, math.ceil(t.obs.shape[0] / cfg.num_minibatches))
        priority = t.priority.double() + 1e-8
        critic_per_batch = max(1, math.ceil(t.critic_h.shape[0] / cfg.num_minibatches))
        critic_priority = t.critic_priority.double() + 1e-8
    for _ in range(cfg.epochs):
        for _ in range(cfg.num_minibatches):
            # the actors: mini-batches of sequences drawn by their mean |advantage|
            m.actor_opt.zero_grad()
            if seq is not None:
                i = torch.multinomial(priority, per_batch, replacement=True, generator=generator)
                logits, _ = m.run_actors(m.actors, t.obs[i], t.mask[i], (t.actor_h[i], t.actor_c[i]), t.agent[i])
                logp, entropy = m.heads.log_prob_entropy(logits, t.mask[i], t.action[i])
                choice = t.choice[i].float()
                pg_loss, clip_frac, approx_kl = ppo_policy_loss(logp, t.logp_old[i], t.adv[i].float(), choice, cfg.clip)
                entropy_mean = (entropy * choice).sum() / choice.sum().clamp(min=1)
                loss = pg_loss - entropy_coef * entropy_mean
                if kick:  # the learner's own states, labelled by the teacher
                    teacher = t.teacher[i]
                    logp_teacher, _ = m.heads.log_prob_entropy(logits, t.mask[i], teacher)
                    taught = choice * (teacher >= 0).any(-1).float()
                    kick_loss = -(logp_teacher * taught).sum() / taught.sum().clamp(min=1)
                    loss = loss + kick * kick_loss
                    greedy, _ = m.heads.sample(logits.detach(), t.mask[i], greedy=True)
                    agree = (greedy == teacher).all(-1).float()
                    logs["kickstart_loss"].append(float(kick_loss.detach()))
                    logs["teacher_agreement"].append(float((agree * taught).sum() / taught.sum().clamp(min=1)))
                loss.backward()
            team.average_gradients(m.actors.parameters())
            torch.nn.utils.clip_grad_norm_(m.actors.parameters(), cfg.max_grad_norm)
            m.actor_opt.step()

            # the critic: mini-batches of environment tracks, by their decisions' mean |advantage|
            m.critic_opt.zero_grad()
            if seq is not None:
                j = torch.multinomial(critic_priority, critic_per_batch, replacement=True, generator=generator)
                rows = table[t.critic_table_index[j]]  # (mb, L, C): the global critic input, built once per env step
                values, _ = m.run_critics(rows, (t.critic_h[j], t.critic_c[j]))  # (mb, L, n_agents)
                weight = t.critic_valid[j].float()
                value_loss = (((values - t.critic_target[j]) ** 2) * weight).sum() / weight.sum().clamp(min=1)
                value_loss.backward()
            team.average_gradients(m.critics.parameters())
            torch.nn.utils.clip_grad_norm_(m.critics.parameters(), cfg.max_grad_norm)
            m.critic_opt.step()
            if seq is not None:
                for k, v in (("policy_loss", pg_loss), ("value_loss", value_loss), ("entropy", entropy_mean),
                             ("clip_frac", clip_frac), ("approx_kl", approx_kl)):
                    logs[k].append(float(v.detach()))
    if seq is None:
        return {}
    out = {k: float(np.mean(v)) for k, v in logs.items()}
    out["explained_variance"] = explained_variance(seq.value_old[seq.valid], seq.returns[seq.valid])
    out["samples"] = int(seq.valid.sum())
    out["choices"] = int(seq.choice.sum())
    return out


# ====================================================================================== run
class Logger:
    """metrics.csv, one row per update (the header grows when a later row brings new columns, e.g.
    the first validation), and optionally TensorBoard."""

    def __init__(self, run_dir: Path, tensorboard: bool):
        self.path = run_dir / "metrics.csv"
        self.rows = list(csv.DictReader(open(self.path))) if self.path.exists() else []
        self.tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
                self.tb = SummaryWriter(str(run_dir / "tb"))
            except ImportError:
                print("tensorboard is not installed: CSV only", file=sys.stderr)

    def write(self, row: dict) -> None:
        self.rows.append(row)
        fields = list(dict.fromkeys(k for r in self.rows for k in r))
        tmp = self.path.with_suffix(".tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fields, restval="")
            w.writeheader()
            w.writerows(self.rows)
        tmp.replace(self.path)
        if self.tb:
            for k, v in row.items():
                if isinstance(v, (int, float)) and math.isfinite(v):
                    self.tb.add_scalar(k, v, row["env_steps"])


def merge_stats(parts: list) -> dict:
    """The workers' rollout statistics as one."""
    return {"episodes": sum(p["episodes"] for p in parts), "terminated": sum(p["terminated"] for p in parts),
            "J": [j for p in parts for j in p["J"]],
            "return": {lv: [r for p in parts for r in p["return"][lv]] for lv in parts[0]["return"]}}


def merge_update_logs(parts: list) -> dict:
    """The workers' per-level update statistics: means of the means, sums of the counts."""
    out = {}
    for lv in parts[0]:
        logs = [p[lv] for p in parts if p[lv]]
        for k in logs[0] if logs else ():
            out[f"{lv}_{k}"] = (sum(x[k] for x in logs) if k in ("samples", "choices")
                                else float(np.mean([x[k] for x in logs])))
    return out


def weights_digest(models: dict) -> str:
    """A hash of every network's weights (actors, behaviour copies, critics) of the worker."""
    h = hashlib.sha256()
    for lv in sorted(models):
        for part in (models[lv].actors, models[lv].behaviour, models[lv].critics):
            for v in part.state_dict().values():
                h.update(v.detach().numpy().tobytes())
    return h.hexdigest()


def save_checkpoint(path: Path, update: int, models: dict, collector: Collector, generator: torch.Generator,
                    team: Team) -> None:
    """The models (the same on every worker) and each worker's collector and generators, written by
    worker 0."""
    workers = team.gather({"collector": pickle.dumps(collector), "generator": generator.get_state(),
                           "torch_rng": torch.get_rng_state(),
                           "weights": weights_digest(models) if team.size > 1 else None})
    if len({w["weights"] for w in workers}) > 1:  # the averaging keeps them equal; never trust it silently
        raise RuntimeError(f"update {update}: the workers' weights differ")
    if team.lead:
        tmp = path.with_suffix(".tmp")
        torch.save({"update": update, "models": {lv: m.state_dict() for lv, m in models.items()}, "workers": workers},
                   tmp)
        tmp.replace(path)


# Where the classes a checkpoint pickles used to live: before the layers moved under `firefight.`
# (hierarchy/ split into levels and runtime; training/ installed as firefight.training) and before
# `Collector` moved from train.py (pickled as firefight.training.train's, or __main__'s when
# train.py ran as a script) to training/rollout.py.
_LEVEL_MODULES = ("agent", "config", "obs_spec", "slots")
_MOVED = {"training.policy_folder": "firefight.policies"}


def _module_now(module: str) -> str:
    if module in _MOVED:
        return _MOVED[module]
    top, _, rest = module.partition(".")
    if top == "hierarchy":
        return f"firefight.{'levels' if rest in _LEVEL_MODULES else 'runtime'}.{rest}"
    if top in ("training", "evaluation", "baselines"):
        return f"firefight.{module}"
    return module


class _CollectorUnpickler(pickle.Unpickler):
    """A pickled collector, also one written before a module it names moved (above)."""

    def find_class(self, module, name):
        if name == "Collector" and module in ("firefight.training.train", "training.train", "__main__"):
            return Collector
        return super().find_class(_module_now(module), name)


def load_collector(data: bytes) -> Collector:
    return _CollectorUnpickler(io.BytesIO(data)).load()


def load_checkpoint(path: Path, cfg: TrainConfig, models: dict, generator: torch.Generator,
                      team: Team) -> tuple[int, Collector]:
    """The models, this worker's collector and generators as checkpointed; returns the updates done
    and the collector."""
    run_dir = path.parent
    ck = torch.load(path, weights_only=False)
    # a checkpoint from before workers existed holds one process's state at the top level
    workers = ck.get("workers") or [{k: ck[k] for k in ("collector", "generator", "torch_rng")}]
    if len(workers) != team.size:
        raise ValueError(f"{run_dir}: resumed with workers {team.size}, the run has {len(workers)}")
    for lv, m in models.items():
        m.load_state_dict(ck["models"][lv])
    mine = workers[team.rank]
    collector = load_collector(mine["collector"])
    if collector.num_envs * team.size != cfg.num_envs:
        raise ValueError(f"{run_dir}: resumed with num_envs {cfg.num_envs}, the run has "
                         f"{collector.num_envs * team.size}")
    collector.cfg = cfg
    generator.set_state(mine["generator"])
    torch.set_rng_state(mine["torch_rng"])
    return ck["update"], collector


def train(cfg: TrainConfig, run_dir, resume: bool = False, quiet: bool = False, export: bool = True,
          stop_after: int | None = None) -> dict:
    """Train (or resume) into run_dir, in `cfg.workers` processes; `stop_after` stops after that
    many updates of this call (checkpointed), as an interrupted run would."""
    args = (cfg, Path(run_dir), resume, quiet, export, stop_after)
    return train_worker(SOLO, *args) if cfg.workers == 1 else run_team(cfg.workers, train_worker, args)


def train_worker(team: Team, cfg: TrainConfig, run_dir: Path, resume: bool, quiet: bool, export: bool,
                 stop_after: int | None) -> dict:
    """One worker's training loop (the whole run with one worker)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(cfg.seed)  # the same initial weights on every worker
    levels, scenario = levels_for(cfg), scenario_for(cfg)
    models = build_models(cfg, levels, scenario)
    caps = levels.capacities_for(scenario.name)
    teachers = {lv: ScriptedPolicy(lv, caps) for lv in models} if cfg.kickstart_coef else None
    rules = {lv: ScriptedPolicy(lv, caps) for lv in cfg.rule_levels}
    generator = torch.Generator().manual_seed(worker_seed(cfg.seed + 1, team.rank))  # the mini-batch draws
    ckpt_path = run_dir / "checkpoint.pt"
    if resume and ckpt_path.exists():
        start, collector = load_checkpoint(ckpt_path, cfg, models, generator, team)
    else:
        start, collector = 0, Collector(cfg, levels, scenario, models, team)
        if team.lead:
            (run_dir / "commit.txt").write_text(git_commit() + "\n")
            (run_dir / "metrics.csv").unlink(missing_ok=True)
    if team.lead:
        (run_dir / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))  # what it runs with
    logger = Logger(run_dir, cfg.tensorboard) if team.lead else None
    t_run = time.perf_counter()
    last_val: dict = {}
    row: dict = {}
    for update in range(start, cfg.total_updates):
        for m in models.values():
            for g in m.actor_opt.param_groups:
                g["lr"] = lr_at(cfg, update, cfg.lr_actor)
            for g in m.critic_opt.param_groups:
                g["lr"] = lr_at(cfg, update, cfg.lr_critic)

        # 1. collect: collection is many small calls, so one thread (two thrash here, 6x slower
        # measured under load); the update's large sequence batches get `torch_threads`
        t0 = time.perf_counter()
        torch.set_num_threads(1)
        kick = kickstart_at(cfg, update)
        transitions, table, stats = collector.collect(models, teachers if kick else None, rules)
        torch.set_num_threads(cfg.torch_threads)
        t1 = time.perf_counter()
        table = torch.from_numpy(table)
        parts = team.gather((stats, collector.env_steps))
        stats, env_steps = merge_stats([p[0] for p in parts]), sum(p[1] for p in parts)
        row = {"update": update + 1, "env_steps": env_steps, "episodes": stats["episodes"],
               "train_J_mean": float(np.mean(stats["J"])) if stats["J"] else float("nan"),
               "terminated_share": stats["terminated"] / stats["episodes"] if stats["episodes"] else float("nan")}
        row.update({f"{lv}_return": float(np.mean(stats["return"][lv])) if stats["return"][lv] else float("nan")
                    for lv in models})

        # 2-5. per trained level: GAE and sequences, PPO epochs, the behaviour policy follows
        update_logs, seconds = {}, {}
        for lv in models:
            if lv in rules:
                continue
            seq = make_sequences(transitions[lv], cfg, models[lv], cfg.reward_clip.get(lv), team)
            if lv not in cfg.trained_levels or not team.any(seq is not None):
                continue
            t_level = time.perf_counter()
            update_logs[lv] = update_level(models[lv], seq, table, cfg, generator, team, kick, entropy_at(cfg, update))
            seconds[f"{lv}_update_s"] = time.perf_counter() - t_level
            models[lv].update_behaviour(cfg)
        row.update(merge_update_logs(team.gather(update_logs)) if update_logs else {})
        row.update(seconds)
        t2 = time.perf_counter()
        steps = cfg.rollout_steps * cfg.num_envs
        row.update({"collect_s": t1 - t0, "update_s": t2 - t1, "collect_steps_per_s": steps / (t1 - t0),
                    "steps_per_s": steps / (t2 - t0), "wall_s": time.perf_counter() - t_run,
                    "lr_actor": lr_at(cfg, update, cfg.lr_actor), "entropy_coef": entropy_at(cfg, update),
                    "kickstart": kick, "workers": team.size})

        # 6. validate, log, checkpoint
        done = team.any(update + 1 == cfg.total_updates or (cfg.time_limit_min and row["wall_s"] > 60 * cfg.time_limit_min))
        interrupted = stop_after is not None and update + 1 - start >= stop_after
        if (update + 1) % cfg.validation.every_updates == 0 or done:
            torch.set_num_threads(1)
            last_val = validate(models, cfg, levels, scenario, team=team)
            torch.set_num_threads(cfg.torch_threads)
            row.update(last_val)
        if team.lead:
            logger.write(row)
        if not quiet and team.lead:
            left = (cfg.total_updates - update - 1) * row["wall_s"] / max(1, update + 1 - start)
            print(f"update {update + 1}/{cfg.total_updates}  env-steps {env_steps}  "
                  f"{row['steps_per_s']:.0f} steps/s (collect {row['collect_steps_per_s']:.0f})  ETA {left / 60:.1f} min  "
                  f"train J {row['train_J_mean']:.1f}" + (f"  val J median {last_val['val_J_median']:.1f}" if "val_J_median" in row else ""),
                  flush=True)
        if (update + 1) % cfg.checkpoint_every == 0 or done or interrupted:
            save_checkpoint(ckpt_path, update + 1, models, collector, generator, team)
        if done or interrupted:
            break
    if export and team.lead:
        export_run(run_dir, run_dir / "policy")
    return {"run_dir": str(run_dir), "last": row, "validation": last_val}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="training/train.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", required=True)
    p.add_argument("--out", required=True, metavar="RUN_DIR")
    p.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    p.add_argument("--no-export", action="store_true", help="skip the policy folder at the end")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=YAML", help="override a config field")
    args = p.parse_args(argv)
    try:
        override = parse_overrides(args.set)
        cfg = load_config(args.config, **override)
        if args.resume and (Path(args.out) / "config.yaml").exists():  # the run's own config, with any --set on top
            cfg = load_config(Path(args.out) / "config.yaml", **override)
    except TrainConfigError as e:
        p.error(str(e))
    train(cfg, args.out, resume=args.resume, quiet=args.quiet, export=not args.no_export)
    return 0


if __name__ == "__main__":
    sys.exit(main())
