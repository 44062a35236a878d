"""Training configs (training/configs/*.yaml): one typed struct, every field checked by name.

    cfg = load_config("training/configs/smoke.yaml")     # TrainConfigError names a bad field

A config may `extends: other.yaml` (same folder) and override any field; the run directory keeps
the resolved config (`config.yaml`), so a run never depends on the files it was built from.
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import yaml

CONFIGS = Path(__file__).resolve().parent / "configs"


class _S(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    pass


class ActorConfig(_S):
    hidden: int = 256                       # paper §4.1: 2-layer LSTM of 256
    layers: int = 2                         # paper §4.1
    fc: tuple[int, int] = (128, 64)         # paper §4.1
    channels: int = 32                      # assumption: slot-CNN channels
    vector_hidden: int = 64                 # assumption: vector-MLP width
    core: str = "lstm"                      # "lstm" (paper) or "mlp" (ablation A3: 3-layer MLP of `hidden`)


class CriticConfig(_S):
    hidden: int = 512                       # paper §4.1: 2-layer LSTM of 512
    layers: int = 2                         # paper §4.1
    fc: tuple[int, int, int] = (256, 128, 64)  # paper §4.1
    core: str = "lstm"


class ValidationConfig(_S):
    seeds: tuple[int, int] = (10000, 10019)  # validation seeds 10000+ (first and last; docs/assumptions.md)
    every_updates: int = 10                  # assumption
    max_steps: int = 0                       # 0: the suite's step limit
    greedy: bool = True                      # argmax, as `hmappo=DIR` runs; false: sampled, seeded (`hmappo_sample`)


class TrainConfig(_S):
    name: str
    suite: str = "static"                   # the benchmark policy trains on static
    scenario_file: str = ""                 # a user scenario YAML instead of `suite` (tests: short episodes)
    seed: int = 0
    hierarchy: str = "hmappo"               # "hmappo" (three levels) or "flat_mappo" (ablation A2: UAV agents only)
    num_envs: int = 16                      # assumption: environments of the run, split over the workers
    workers: int = 1                        # training processes, one per core (data parallel, train.py)
    rollout_steps: int = 200                # paper §5.2: rollouts of 200 steps
    total_updates: int = 100
    time_limit_min: float = 0.0             # stop after this much wall time (0: none); lr follows total_updates
    seq_len: int = 20                       # paper §5.2: sequences of 20 decisions
    epochs: int = 3                         # paper §4.3 / Algorithm A1
    num_minibatches: int = 4                # assumption
    gamma: float = 0.99                     # paper §4.3
    gae_lambda: float = 0.95                # paper §4.3
    clip: float = 0.2                       # paper §4.3
    entropy_coef: float = 0.01              # assumption (Table 10 missing)
    entropy_final: float | None = None      # cosine from entropy_coef to this over total_updates (None: constant)
    max_grad_norm: float = 0.5              # paper §5.2
    lr_actor: float = 3e-4                  # paper §5.2
    lr_critic: float = 3e-4                 # paper §5.2 (separate optimiser; same start, assumption)
    lr_final: float = 1e-5                  # paper §5.2: cosine to 1e-5
    old_policy: str = "hard"                # "hard" copy (standard PPO) or "soft" (paper Algorithm A1 line 57)
    tau: float = 0.001                      # paper Algorithm A1: soft update rate
    value_norm: bool = True                 # ValueNorm per level (MAPPO), see docs/training.md
    reward_clip: dict[str, float] = {}      # level -> |reward| per step cap (assumption; runaway CCA)
    actors: str = "per_agent"               # "per_agent" (paper §4.1), "shared", "shared_id"
    critics: str = "shared"                 # "shared" per level (paper §4.2) or "per_agent" (A4)
    alpha: float | None = None              # override levels.yaml rewards.ba.alpha (A5: 0)
    trained_levels: tuple[str, ...] = ("cca", "ba", "ua")
    # levels that play the scripted rule (firefight/runtime/runner.py::ScriptedPolicy) in collection,
    # validation and the exported folder, with no network: never trained. Not in the paper; an
    # experiment (the trained UAs converge onto the rule, docs/training.md), so the run's updates go
    # to the levels above
    rule_levels: tuple[str, ...] = ()
    # kickstarting (Schmitt et al. 2018, arXiv:1803.03835): the actor loss adds kickstart_coef x the
    # cross-entropy to the scripted hierarchy's action on the learner's own states (DAgger-style
    # labels), the weight falling linearly to 0 over kickstart_updates. Not in the paper; 0: plain PPO
    kickstart_coef: float = 0.0
    kickstart_updates: int = 0
    actor: ActorConfig = ActorConfig()
    critic: CriticConfig = CriticConfig()
    validation: ValidationConfig = ValidationConfig()
    checkpoint_every: int = 10              # updates
    torch_threads: int = 2                  # the update phase's threads (this machine's cores); collection uses 1
    tensorboard: bool = False               # needs the tensorboard package (not pinned here)


class TrainConfigError(ValueError):
    pass


CHOICES = {"hierarchy": ("hmappo", "flat_mappo"), "old_policy": ("hard", "soft"), "actors": ("per_agent", "shared", "shared_id"),
           "critics": ("shared", "per_agent")}
POSITIVE = ("num_envs", "workers", "rollout_steps", "total_updates", "seq_len", "epochs", "num_minibatches", "torch_threads",
            "checkpoint_every")


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        # a mapping overrides key by key; an empty one clears the field (flat_mappo.yaml's reward_clip)
        out[k] = _merge(out[k], v) if isinstance(v, dict) and v and isinstance(out.get(k), dict) else v
    return out


def _read(path: Path) -> dict:
    raw = yaml.safe_load(path.read_text()) or {}
    parent = raw.pop("extends", None)
    return _merge(_read(path.parent / parent), raw) if parent else raw


def parse_overrides(items: list[str]) -> dict:
    """`--set FIELD=YAML` items -> {field: value} for `load_config` (a mapping value overrides key by key)."""
    override = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise TrainConfigError(f"--set {item!r}: expected FIELD=YAML, e.g. --set lr_actor=1e-3")
        value = yaml.safe_load(value)
        try:  # YAML 1.1 reads 3e-3 as a string
            value = float(value) if isinstance(value, str) else value
        except ValueError:
            pass
        override[key] = value
    return override


def load_config(path, **override) -> TrainConfig:
    path = Path(path)
    if not path.is_file() and (CONFIGS / path.name).is_file():
        path = CONFIGS / path.name
    return from_dict(_merge(_read(path), override), str(path))


def from_dict(raw: dict, where: str = "config") -> TrainConfig:
    try:
        cfg = msgspec.convert(raw, TrainConfig)
    except msgspec.ValidationError as e:
        raise TrainConfigError(f"{where}: {e}") from None
    for field, allowed in CHOICES.items():
        if getattr(cfg, field) not in allowed:
            raise TrainConfigError(f"{where}: field `{field}` is {getattr(cfg, field)!r}, expected one of {allowed}")
    for field in POSITIVE:
        if getattr(cfg, field) <= 0:
            raise TrainConfigError(f"{where}: field `{field}` must be > 0, got {getattr(cfg, field)}")
    if cfg.num_envs % cfg.workers:
        raise TrainConfigError(f"{where}: field `num_envs` ({cfg.num_envs}) must split evenly over `workers` ({cfg.workers})")
    for field in ("gamma", "gae_lambda", "tau"):
        if not 0.0 < getattr(cfg, field) <= 1.0:
            raise TrainConfigError(f"{where}: field `{field}` must be in (0, 1], got {getattr(cfg, field)}")
    if not 0.0 < cfg.clip < 1.0:
        raise TrainConfigError(f"{where}: field `clip` must be in (0, 1), got {cfg.clip}")
    if cfg.alpha is not None and not 0.0 <= cfg.alpha <= 1.0:
        raise TrainConfigError(f"{where}: field `alpha` must be in [0, 1], got {cfg.alpha}")
    for core, field in ((cfg.actor.core, "actor.core"), (cfg.critic.core, "critic.core")):
        if core not in ("lstm", "mlp"):
            raise TrainConfigError(f"{where}: field `{field}` is {core!r}, expected 'lstm' or 'mlp'")
    if cfg.entropy_coef < 0 or (cfg.entropy_final is not None and cfg.entropy_final < 0):
        raise TrainConfigError(f"{where}: fields `entropy_coef` and `entropy_final` must be >= 0")
    if cfg.kickstart_coef < 0 or cfg.kickstart_updates < 0:
        raise TrainConfigError(f"{where}: fields `kickstart_coef` and `kickstart_updates` must be >= 0")
    if cfg.kickstart_coef > 0 and (cfg.kickstart_updates == 0 or cfg.hierarchy != "hmappo"):
        raise TrainConfigError(f"{where}: field `kickstart_coef` needs `kickstart_updates` > 0 and hierarchy hmappo "
                               f"(the teacher is the scripted hierarchy; Flat MAPPO has none)")
    known = policy_levels(cfg)
    for lv in (*cfg.trained_levels, *cfg.reward_clip):
        if lv not in known:
            raise TrainConfigError(f"{where}: level {lv!r} in `trained_levels`/`reward_clip` is not one of "
                                   f"{cfg.hierarchy}'s levels {known}")
    for lv in cfg.rule_levels:
        if cfg.hierarchy != "hmappo" or lv not in known:
            raise TrainConfigError(f"{where}: level {lv!r} in `rule_levels` is not one of the hierarchy's levels "
                                   f"('cca', 'ba', 'ua'; Flat MAPPO has no scripted rule)")
    if set(cfg.rule_levels) >= set(known):
        raise TrainConfigError(f"{where}: field `rule_levels` names every level; nothing would be trained")
    lo, hi = cfg.validation.seeds
    if lo < 10000 or hi < lo or hi >= 10**9:
        raise TrainConfigError(f"{where}: field `validation.seeds` must be validation seeds 10000 <= first <= last "
                               f"< 10^9, got {list(cfg.validation.seeds)} (never the evaluation seeds 0..N-1)")
    return cfg


def policy_levels(cfg: TrainConfig) -> tuple[str, ...]:
    """The levels a config's policy has: the hierarchy's three, or Flat MAPPO's one."""
    return ("flat",) if cfg.hierarchy == "flat_mappo" else ("cca", "ba", "ua")


def to_dict(cfg: TrainConfig) -> dict:
    return msgspec.to_builtins(cfg)
