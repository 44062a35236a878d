"""The world as messages: what the simulator sends, and an agent's view rebuilt from it.

`layout_message` and `world_message` turn a simulator environment into the EpisodeLayout and
WorldState messages (docs/interfaces.md). `WorldView` is the receiving side: a batch-of-1
FireFightSim whose arrays are filled only from those messages, so the agents' observation builders
and action masks run the very code (`core.check_command`) the simulator judges commands with.
Hotspots enter the view as they appear in world states; nothing about future arrivals is sent.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from firefight_msgs_json import EpisodeLayout, Outbox, WorldState
from sim_node import core as C
from sim_node.layout import build_airspace
from sim_node.scenario import Scenario


def episode_id(sim: C.FireFightSim, b: int) -> str:
    return f"{sim.scenario.name}/{int(sim.ei[b, C.SEED])}"


def layout_message(sim: C.FireFightSim, b: int, outbox: Outbox) -> EpisodeLayout:
    lay = sim.layouts[b]
    return outbox.make(
        EpisodeLayout, int(sim.ei[b, C.T]), episode_id=episode_id(sim, b), suite=sim.scenario.name,
        seed=int(sim.ei[b, C.SEED]), flight_mode=sim.flight_mode, map_side_km=sim.scenario.map.side_km,
        bases=[tuple(p) for p in lay.bases.tolist()], sources=[tuple(p) for p in lay.sources.tolist()],
        source_quality=lay.quality.tolist(), uav_home=sim.home.tolist(),
        hotspot_capacity=sim.n_hotspots,
        nofly_polygons=[[tuple(v) for v in p.tolist()] for p in lay.polygons])


def world_message(sim: C.FireFightSim, b: int, outbox: Outbox, links_cut: list[str] = ()) -> WorldState:
    uf, ui = sim.uf[b], sim.ui[b]
    present = np.flatnonzero(sim.hi[b, :, C.PRESENT])
    hf, hi = sim.hf[b, present], sim.hi[b, present]
    return outbox.make(
        WorldState, int(sim.ei[b, C.T]), episode_id=episode_id(sim, b),
        wind_mps=float(sim.ef[b, C.WIND]), wind_dir_deg=float(sim.ef[b, C.WIND_DIR]),
        uav_x=uf[:, C.UX].tolist(), uav_y=uf[:, C.UY].tolist(), uav_fuel=uf[:, C.FUEL].tolist(),
        uav_water=uf[:, C.WATER].tolist(), uav_task=ui[:, C.TASK].tolist(),
        uav_target=ui[:, C.TARGET].tolist(), uav_done=(ui[:, C.DONE] != 0).tolist(),
        uav_failed=(ui[:, C.FAILED] != 0).tolist(), uav_at_base=(ui[:, C.AT_BASE] != 0).tolist(),
        uav_at_source=ui[:, C.AT_SOURCE].tolist(), uav_at_hotspot=ui[:, C.AT_HOT].tolist(),
        uav_status=ui[:, C.STATUS].tolist(), uav_holding_slot=ui[:, C.SLOT].tolist(),
        uav_drops=ui[:, C.UAV_DROPS].tolist(),
        hotspot_id=present.tolist(),
        hotspot_x=hf[:, C.HX].tolist(), hotspot_y=hf[:, C.HY].tolist(),
        hotspot_intensity=hf[:, C.INTENSITY].tolist(), hotspot_priority=hi[:, C.PRIORITY].tolist(),
        hotspot_appear_step=hi[:, C.APPEAR_STEP].tolist(), events=sim.event_causes(b),
        done=bool(sim.ei[b, C.ENV_DONE]), links_cut=list(links_cut))


class ViewError(ValueError):
    """A message does not fit the view (wrong episode, UAV count, hotspot id out of range)."""


class WorldView(C.FireFightSim):
    """An agent's picture of the world, rebuilt from EpisodeLayout + WorldState messages only."""

    def __init__(self, scenario: Scenario):
        super().__init__(scenario, batch_size=1)
        self.episode_id: str | None = None
        self.known = np.zeros(self.sites.shape[1], np.bool_)
        self.step_seen = -1

    def load(self, msg: EpisodeLayout) -> None:
        sc = self.scenario
        if msg.flight_mode not in ("planned", "direct"):
            raise ViewError(f"{msg.SCHEMA}: field `$.flight_mode` is {msg.flight_mode!r}, expected 'planned' or 'direct'")
        bad = [i for i, h in enumerate(msg.uav_home) if h >= len(msg.bases)]
        if bad:
            raise ViewError(f"{msg.SCHEMA}: field `$.uav_home[{bad[0]}]` is {msg.uav_home[bad[0]]}, "
                            f"there are {len(msg.bases)} bases")
        if (len(msg.bases), len(msg.sources), len(msg.uav_home)) != (self.n_bases, self.n_sources, self.n_uav):
            raise ViewError(f"{msg.SCHEMA}: {len(msg.bases)} bases, {len(msg.sources)} sources, "
                            f"{len(msg.uav_home)} UAVs do not match scenario {sc.name!r}")
        if msg.hotspot_capacity != self.n_hotspots:
            raise ViewError(f"{msg.SCHEMA}: field `$.hotspot_capacity` is {msg.hotspot_capacity}, "
                            f"scenario {sc.name!r} has {self.n_hotspots}")
        polygons = [np.asarray(p, float) for p in msg.nofly_polygons]
        air = build_airspace(polygons, sc.nofly.zones + sc.nofly.ravines, sc.map.cell_m / 1000)
        self.ei[0] = 0
        self.ef[0] = 0.0
        self.hi[0] = 0
        self.hf[0] = 0.0
        self.flight_mode = msg.flight_mode
        self.load_airspace(0, air, msg.flight_mode == "planned")
        self.sites[0] = 0.0
        self.sites[0, : self.n_bases] = msg.bases
        self.sites[0, self.n_bases: self.n_bases + self.n_sources] = msg.sources
        self.sf[0, :, :2] = msg.sources
        self.sf[0, :, 2] = msg.source_quality
        self.home = np.asarray(msg.uav_home, np.int64)
        self.ui[0, :, C.HOME] = self.home
        self.ui[0, :, C.SLOT_SITE] = -1  # not sent: only the simulator's slot choice reads it
        self.known[:] = False
        self.known[: self.n_bases + self.n_sources] = True
        self.known |= self.place_slots(0, self.known[: self.n_fixed_sites])  # the sources' holding slots
        self.fill_site_tables(0, self.known, self.known.copy())
        self.episode_id = msg.episode_id
        self.step_seen = -1

    def update(self, msg: WorldState) -> None:
        """Fill the view from a world state; a message that does not fit raises ViewError naming
        the field and leaves the view as it was."""
        if msg.episode_id != self.episode_id:
            raise ViewError(f"{msg.SCHEMA}: episode {msg.episode_id!r}, but the layout was for {self.episode_id!r}")
        if len(msg.uav_x) != self.n_uav:
            raise ViewError(f"{msg.SCHEMA}: field `$.uav_x` has {len(msg.uav_x)} UAVs, scenario has {self.n_uav}")
        if msg.step < self.step_seen:
            raise ViewError(f"{msg.SCHEMA}: field `$.step` went back from {self.step_seen} to {msg.step}")
        uav_f, uav_i, ids, hot_f, hot_i = _world_arrays(msg)
        n_slots = self.slot_ok.shape[2]
        field, i = _apply_world(self.uf[0], self.ui[0], self.hf[0], self.hi[0], uav_f, uav_i, ids, hot_f, hot_i,
                                self.home, self.n_sources, self.n_hotspots, n_slots)
        if field >= 0:
            name = _MISFIT_FIELDS[field]
            value = ids[i] if field <= 1 else uav_i[i, _MISFIT_COLUMN[field]]
            raise ViewError(f"{msg.SCHEMA}: field `$.{name}[{i}]` is {value}, which does not fit "
                            f"(capacity {self.n_hotspots} hotspots, {self.n_sources} sources, {n_slots} "
                            f"holding slots; ids unique; a target matches its task)")
        hf = self.hf[0]
        site = self.n_bases + self.n_sources + ids
        new = site[~self.known[site]]
        if new.size:
            self.sites[0, new] = hf[new - self.n_bases - self.n_sources][:, [C.HX, C.HY]]
            fresh = np.zeros_like(self.known)
            fresh[new] = True
            fresh |= self.place_slots(0, fresh[: self.n_fixed_sites])  # and their holding slots
            self.known |= fresh
            self.fill_site_tables(0, self.known, fresh)
        self.ei[0, C.T] = msg.step
        self.ei[0, C.ENV_DONE] = int(msg.done)
        self.step_seen = msg.step


# the view's columns each world-state field fills, in _world_arrays' order
_UAV_F = np.array([C.UX, C.UY, C.FUEL, C.WATER])
_UAV_I = np.array([C.TASK, C.TARGET, C.DONE, C.FAILED, C.AT_BASE, C.AT_SOURCE, C.AT_HOT, C.STATUS, C.UAV_DROPS,
                   C.SLOT])
_HOT_F = np.array([C.HX, C.HY, C.INTENSITY])
_HOT_I = np.array([C.PRIORITY, C.APPEAR_STEP])
_last_world: list = [None, None]


def _world_arrays(msg: WorldState):
    """The world state's lists as arrays, converted once per message: in one process every agent
    receives the same message object (a one-entry cache keyed by identity)."""
    if _last_world[0] is not msg:
        _last_world[1] = (
            np.array([msg.uav_x, msg.uav_y, msg.uav_fuel, msg.uav_water], np.float64).T,
            np.array([msg.uav_task, msg.uav_target, msg.uav_done, msg.uav_failed, msg.uav_at_base,
                      msg.uav_at_source, msg.uav_at_hotspot, msg.uav_status, msg.uav_drops, msg.uav_holding_slot],
                     np.int64).T,
            np.array(msg.hotspot_id, np.int64),
            np.array([msg.hotspot_x, msg.hotspot_y, msg.hotspot_intensity], np.float64).T.reshape(-1, 3),
            np.array([msg.hotspot_priority, msg.hotspot_appear_step], np.int64).T.reshape(-1, 2))
        _last_world[0] = msg
    return _last_world[1]


_MISFIT_FIELDS = ("hotspot_id", "hotspot_id", "uav_at_source", "uav_at_hotspot", "uav_target", "uav_holding_slot")
_MISFIT_COLUMN = (-1, -1, 5, 6, 1, 9)  # the uav_i column of each UAV field above


@njit(cache=True)
def _apply_world(uf, ui, hf, hi, uav_f, uav_i, ids, hot_f, hot_i, home, n_src, n_hot, n_slots):
    """Check the message's indices (_first_misfit), and only if they all fit write its arrays into
    the view's (one environment's uf, ui, hf, hi). Returns _first_misfit's (field, index)."""
    field, i = _first_misfit(ids, uav_i[:, 0], uav_i[:, 1], uav_i[:, 5], uav_i[:, 6], uav_i[:, 9], home, n_src,
                             n_hot, n_slots)
    if field >= 0:
        return field, i
    for u in range(uf.shape[0]):
        for c in range(_UAV_F.shape[0]):
            uf[u, _UAV_F[c]] = uav_f[u, c]
        for c in range(_UAV_I.shape[0]):
            ui[u, _UAV_I[c]] = uav_i[u, c]
    hi[:, C.PRESENT] = 0
    for r in range(ids.shape[0]):
        k = ids[r]
        hi[k, C.PRESENT] = 1
        for c in range(_HOT_F.shape[0]):
            hf[k, _HOT_F[c]] = hot_f[r, c]
        for c in range(_HOT_I.shape[0]):
            hi[k, _HOT_I[c]] = hot_i[r, c]
    return -1, -1


@njit(cache=True)
def _first_misfit(ids, task, target, at_source, at_hot, slot, home, n_src, n_hot, n_slots):
    """(field code, index) of the first index the kernels could not follow, or (-1, -1).
    Codes: 0 hotspot id out of range, 1 repeated, 2 at_source, 3 at_hotspot, 4 target, 5 slot."""
    seen = np.zeros(n_hot, np.bool_)
    for i in range(ids.shape[0]):
        if ids[i] >= n_hot:
            return 0, i
        if seen[ids[i]]:
            return 1, i
        seen[ids[i]] = True
    for i in range(task.shape[0]):
        if at_source[i] >= n_src:
            return 2, i
        if at_hot[i] >= n_hot:
            return 3, i
        if slot[i] >= n_slots:
            return 5, i
        k = task[i]
        if k == C.GOTO_HOTSPOT or k == C.DROP:
            if target[i] < 0 or target[i] >= n_hot or not seen[target[i]]:
                return 4, i
        elif k == C.GOTO_WATER or k == C.SCOOP:
            if target[i] < 0 or target[i] >= n_src:
                return 4, i
        elif k == C.RETURN and target[i] != home[i]:
            return 4, i
    return -1, -1
