"""Each level's observation layout as data, and its hash `obs_spec_hash`.

A policy is trained against one layout: which features sit where, in slots of which entities, how
they are normalised, and which heads the logits feed. The layout follows from the capacities
(`levels.yaml`, per suite), the builders' field order (`command_center_node/cca.py`,
`base_node/ba.py`, `uav_node/ua.py`; docs/spaces.md) and the normalisation constants. Export writes
the hash into a policy folder's metadata; every loader (the nodes, `--method hmappo=DIR`) refuses a
folder whose hash differs from the build's, naming both. `FEATURES_VERSION` is bumped whenever a
builder changes what a feature means without changing any size.

The same data drives the actor's encoder (training/networks.py): `entity` segments go through the
1-D CNN over their slots, `vector` segments through the MLP.

Not part of the hash: scenario constants the features are already normalised by (map side, step
limit), so a policy trained on `static` loads for a shortened `static`.
"""

from __future__ import annotations

import hashlib
import json

from firefight_msgs_json.messages import UAV_STATUS_MAX
from firefight.levels.config import Levels

FEATURES_VERSION = 2  # 2: status codes gained waiting_takeoff (1; the later codes moved up by one)
STATUS = f"status/{UAV_STATUS_MAX}"  # the status code normalised by the largest one


def level_specs(levels: Levels, suite: str) -> dict:
    """{level: {"obs": D, "segments": [...], "heads": [[name, size], ...], "outputs": A}} in
    observation order; a segment is {"name", "kind": "entity" | "vector", "slots", "fields"}."""
    c = levels.capacities_for(suite)

    def seg(name, kind, slots, fields):
        return {"name": name, "kind": kind, "slots": slots, "fields": list(fields)}

    cca = [seg("hotspot", "entity", c.hotspots, ("x", "y", "intensity/I_norm", "priority/10")),
           seg("base", "entity", c.bases, ("x", "y", "available_share")),
           seg("uav", "entity", c.uavs, [f"home_{m}" for m in range(c.bases)] + ["x", "y", STATUS]),
           seg("source", "entity", c.sources, ("x", "y", "quality")),
           seg("mission", "vector", 1, ("step/limit",))]
    ba = [seg("hotspot", "entity", c.ba_hotspots, ("dx", "dy", "intensity/I_norm", "priority/10")),
          seg("uav", "entity", c.ba_uavs, ("dx", "dy", "fuel/F_max", "water/C_max", STATUS)),
          seg("source", "entity", c.ba_sources, ("dx", "dy", "quality")),
          seg("base_status", "vector", 1, ("available/N_j", "pending/K_j", "step/limit"))]
    ua = [seg("ba_command", "vector", 1, ("has_task", "task_dx", "task_dy")),
          seg("own", "vector", 1, ("x", "y", "fuel/F_max", "water/C_max", STATUS, "at_source", "at_task",
                                   "home_distance")),
          seg("source", "entity", c.ua_sources, ("dx", "dy", "quality", "is_target")),
          seg("neighbour", "entity", c.ua_neighbours, ("dx", "dy", STATUS))]
    # Flat MAPPO's UAV (firefight/runtime/flat_env.py): the UA's features, its "task" its current target,
    # then the global hotspot and source slots; one Discrete head (the two heads joined, exact mask)
    flat = ua + [seg("hotspot", "entity", c.flat_hotspots, ("dx", "dy", "intensity/I_norm", "priority/10")),
                 seg("global_source", "entity", c.flat_sources, ("dx", "dy", "quality"))]
    heads = {"cca": [[f"base_for_slot_{k}", c.bases] for k in range(c.hotspots)],
             "ba": [["uav", c.ba_uavs], ["hotspot", c.ba_hotspots]],
             "ua": [["macro", 5], ["source", c.ua_source_head]],
             "flat": [["action", c.flat_actions]]}
    out = {}
    for level, segments, obs in (("cca", cca, c.cca_obs), ("ba", ba, c.ba_obs), ("ua", ua, c.ua_obs),
                                 ("flat", flat, c.flat_obs)):
        width = sum(s["slots"] * len(s["fields"]) for s in segments)
        assert width == obs, (level, width, obs)  # the layout above is the builders' (docs/spaces.md)
        out[level] = {"obs": obs, "segments": segments, "heads": heads[level],
                      "outputs": sum(n for _, n in heads[level])}
    return out


def obs_spec(levels: Levels, suite: str) -> dict:
    """Everything a policy's inputs and outputs depend on."""
    caps = levels.capacities_for(suite)
    return {"features_version": FEATURES_VERSION,
            "capacities": {k: getattr(caps, k) for k in caps.__struct_fields__},
            "normalisation": {"intensity": levels.normalisation.intensity},
            "levels": level_specs(levels, suite)}


def obs_spec_hash(levels: Levels, suite: str) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of `obs_spec`."""
    text = json.dumps(obs_spec(levels, suite), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
