"""Every policy a level's agent can run, and their loading: the one module the runtime (the bus,
the nodes, `firefight eval`) and the trainer both import.

A level policy has the shape of the exported TorchScript policy (batch-first):
    logits, state = policy(obs (B, D) float32, mask (B, A) bool, state)
`initial_state(n)` gives the recurrent state for n agents (None for memoryless ones).
`RandomPolicy` (uniform over the feasible actions), `ScriptedPolicy` (each level's scripted rule)
and `TorchScriptPolicy` (an exported file) are interchangeable; `agent_policy` picks one from a
node's `policy` parameter.

A policy folder: one TorchScript file per level (or per agent) and `policy.json`, its metadata.

    policies/hmappo/
        policy.json        format, obs_spec_hash, capacities, per level: actors, files, heads, state
        cca.pt  ba.pt  ua.pt            shared actors: one file per level
        ba_0.pt ba_1.pt ...             or independent actors: one file per agent
        flat.pt  or  flat_0.pt ...      a Flat MAPPO folder (training/configs/flat_mappo.yaml): one level

`policy.json`:

    {"format": "firefight-policy/1",
     "obs_spec_hash": "dbb58b94ef76ce56",          # firefight/levels/obs_spec.py, of the build that exported it
     "suite": "static",                            # whose capacities
     "capacities": {...}, "obs_spec": {...},
     "levels": {"ua": {"actors": "shared", "file": "ua.pt",          # or "per_agent", "files": [...]
                       "obs": 29, "outputs": 10, "heads": [["macro", 5], ["source", 5]],
                       "state": {"layers": 2, "hidden": 256}}, ...},
                                  # or {"actors": "rule", "rule": "scripted", ...}: a level trained
                                  # with `rule_levels` plays the scripted rule, no file
     "network": {...}, "config": {...}, "commit": "...", "validation": null}

Each file holds a scripted module with the policy interface above:
`logits, state = module(obs (B, D) float32, mask (B, A) bool, state)`, state `(h, c)` each
`(B, layers, hidden)`, and `module.initial_state(B)`; `torch.jit.load` alone loads it.
`load_policy_folder(dir, levels, suite)` refuses a folder whose `obs_spec_hash` is not this
build's, naming both (before torch is imported, so a refusal is quick). `TorchScriptPolicy` adapts a module to numpy in, numpy logits out; every
agent holds its own loaded module, at batch 1, on the one torch thread `use_one_thread` sets
(batched calls differ in the last bits and can flip an argmax).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from base_node import ba as BA
from command_center_node import cca as CCA
from firefight.levels.obs_spec import obs_spec_hash
from uav_node import ua as UA

FORMAT = "firefight-policy/1"
METADATA = "policy.json"
LEVELS = ("cca", "ba", "ua")
# torch 2.13 marks torch.jit deprecated in favour of torch.export; TorchScript is still the format
# these folders hold (a self-contained file any libtorch loads), so its notice is not repeated per load
warnings.filterwarnings("ignore", message=r"`torch\.jit\.(load|save|script)` is deprecated", category=DeprecationWarning)


class PolicyFolderError(ValueError):
    """A policy folder that cannot be used here; the message names the folder and what is wrong."""


def use_one_thread() -> None:
    """One torch thread per process (a node; or the in-process runner, as a node runs)."""
    import torch
    torch.set_num_threads(1)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # already set, or inter-op work has started: it stays as it is
        pass


class RandomPolicy:
    """Uniform over the feasible actions of every head."""

    def initial_state(self, n):
        return None

    def __call__(self, obs, mask, state):
        return np.zeros(mask.shape, np.float32), state


class ScriptedPolicy:
    """The scripted rule of one level (CCA: nearest base with load balance; BA: nearest available
    UAV to the most urgent pending hotspot; UA: the reference behaviour), from obs and mask only."""

    def __init__(self, level: str, caps):
        self.level, self.caps = level, caps

    def initial_state(self, n):
        return None

    def __call__(self, obs, mask, state):
        if self.level == "cca":
            return CCA.scripted_logits(obs, mask, self.caps), state
        if self.level == "ba":
            return BA.scripted_logits(obs, mask, self.caps.ba_uavs), state
        return UA.scripted_logits(obs, mask, self.caps.ua_sources), state


class TorchScriptPolicy:
    """One agent's policy from a TorchScript file: numpy observation and mask in, numpy logits out,
    the recurrent state (torch tensors) carried by the caller."""

    def __init__(self, path: Path):
        import torch
        self.torch = torch
        self.path = Path(path)
        self.module = torch.jit.load(str(self.path))
        self.module.eval()

    def initial_state(self, n: int):
        return self.module.initial_state(n)

    def __call__(self, obs: np.ndarray, mask: np.ndarray, state):
        torch = self.torch
        with torch.inference_mode():
            logits, state = self.module(torch.from_numpy(np.ascontiguousarray(obs, np.float32)),
                                        torch.from_numpy(np.ascontiguousarray(mask, np.bool_)), state)
        return logits.numpy(), state


class PolicyFolder:
    def __init__(self, path, meta: dict, caps):
        self.path = Path(path)
        self.meta = meta
        self.caps = caps

    def file_for(self, level: str, agent: int) -> Path:
        entry = self.meta["levels"][level]
        if entry["actors"] == "shared":
            return self.path / entry["file"]
        files = entry["files"]
        if not 0 <= agent < len(files):
            raise PolicyFolderError(f"{self.path}: level {level!r} has {len(files)} per-agent actors, "
                                    f"no file for agent {agent}")
        return self.path / files[agent]

    def policy(self, level: str, agent: int):
        """A freshly loaded module for one agent (its own, as each node loads its own); the
        scripted rule for a level the folder marks `"actors": "rule"`."""
        if self.meta["levels"][level]["actors"] == "rule":
            return ScriptedPolicy(level, self.caps)
        return TorchScriptPolicy(self.file_for(level, agent))


def read_metadata(path) -> dict:
    path = Path(path)
    meta_path = path / METADATA
    try:
        meta = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise PolicyFolderError(f"{path}: not a policy folder (no {METADATA}); write one with "
                                f"`python training/export.py --random --out {path}`") from None
    except json.JSONDecodeError as e:
        raise PolicyFolderError(f"{meta_path}: not valid JSON ({e})") from None
    if meta.get("format") != FORMAT:
        raise PolicyFolderError(f"{meta_path}: field `format` is {meta.get('format')!r}, this build reads {FORMAT!r}")
    return meta


def load_policy_folder(path, levels, suite: str, required: tuple = LEVELS) -> PolicyFolder:
    """Read and check a policy folder for `suite`'s observation spec and the `required` levels (the
    hierarchy's; Flat MAPPO's is `("flat",)`); every file it names must exist."""
    path = Path(path)
    meta = read_metadata(path)
    want = obs_spec_hash(levels, suite)
    got = meta.get("obs_spec_hash")
    if got != want:
        raise PolicyFolderError(
            f"{path}: policy exported for observation spec obs_spec_hash {got}, this build's observation spec "
            f"for suite {suite!r} is obs_spec_hash {want}; re-export the policy, or run the build it was "
            f"trained with")
    for level in required:
        entry = meta.get("levels", {}).get(level)
        if entry is None:
            have = sorted(meta.get("levels", {}))
            raise PolicyFolderError(f"{path / METADATA}: field `levels.{level}` is missing (the folder has {have})")
        if entry.get("actors") not in ("shared", "per_agent", "rule"):
            raise PolicyFolderError(f"{path / METADATA}: field `levels.{level}.actors` is {entry.get('actors')!r}, "
                                    f"expected 'shared', 'per_agent' or 'rule'")
        if entry["actors"] == "rule":
            if level == "flat" or entry.get("rule") != "scripted":
                raise PolicyFolderError(f"{path / METADATA}: field `levels.{level}.rule` is {entry.get('rule')!r}, "
                                        f"expected 'scripted' (a hierarchy level's scripted rule)")
            continue
        files = [entry["file"]] if entry["actors"] == "shared" else entry["files"]
        for f in files:
            if not (path / f).is_file():
                raise PolicyFolderError(f"{path}: `levels.{level}` names {f}, which is not there")
    return PolicyFolder(path, meta, levels.capacities_for(suite))


def agent_policy(spec: str, level: str, agent: int, levels, scenario, sample: bool = False):
    """One agent's policy from a node's `policy` parameter: "scripted", "random" or a policy folder;
    returns (policy, greedy). A folder's policy is argmax unless `sample`."""
    caps = levels.capacities_for(scenario.name)
    if spec == "scripted":
        return ScriptedPolicy(level, caps), True
    if spec == "random":
        return RandomPolicy(), False
    folder = load_policy_folder(spec, levels, scenario.name)
    use_one_thread()
    return folder.policy(level, agent), not sample
