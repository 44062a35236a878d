"""Draw an episode as PNG maps (like the paper's Figs. 2-4): the airspace with bases, water sources,
hotspots, no-fly zones and UAV tracks coloured by task, a zoom on the fire, and a time panel.

Uses matplotlib's object API (Figure + FigureCanvasAgg) only, so it never touches pyplot's global
state and works headless. One figure per requested step; `render_episode` returns the paths written.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle

from sim_node import core as C
from sim_node.episode import EpisodeResult

STATUS_COLORS = {  # one colour per task; blue = water legs, purple/magenta = fire legs
    "standby": "0.55", "waiting_takeoff": "0.35", "to_water": "tab:blue", "scooping": "tab:cyan", "to_hotspot": "tab:purple",
    "at_hotspot": "magenta", "returning": "tab:green", "holding": "tab:olive",
    "failed_returning": "black", "repairing": "tab:brown",
}
CMAP = colormaps["YlOrRd"]


def render_episode(result: EpisodeResult, path: str, steps: list[int], figures: list | None = None) -> list[str]:
    """Write the map at the final step to `path`, and one `<stem>_tNNNN<suffix>` per step in `steps`.
    If `figures` is a list, each Figure drawn is appended to it (in the order of the paths returned)
    and kept rather than cleared, for inspection."""
    if result.history is None:
        raise ValueError("render_episode needs an episode run with record=True")
    ep = _Episode(result)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    written = [_draw(ep, ep.T, out, keep=figures)]
    for s in sorted({min(max(int(s), 0), ep.T) for s in steps}):  # clip to the episode
        written.append(_draw(ep, s, out.with_name(f"{out.stem}_t{s:04d}{out.suffix}"), marker=True, keep=figures))
    return written


class _Episode:
    """Everything the frames share, computed once."""

    def __init__(self, result: EpisodeResult):
        sim, sc = result.sim, result.sim.scenario
        h = result.history.arrays()
        self.xy, self.status, self.intensity, self.drops = h["xy"], h["status"], h["intensity"], h["drops"]
        # the hotspots of the episode: the layout's and any injected (sim_node/injections.py)
        rows = sim.hotspots_in_episode(0)
        self.intensity = self.intensity[:, rows]
        self.hot_xy = sim.hf[0, rows][:, [C.HX, C.HY]]
        appear = sim.hi[0, rows, C.APPEAR_STEP]
        self.appear = np.where(appear >= 0, appear, np.iinfo(np.int64).max)  # -1: an arrival that never came
        self.T = len(self.xy) - 1
        self.lay, self.raster, self.sc, self.m = sim.layouts[0], sim.raster[0], sc, result.metrics
        self.side = sc.map.side_km
        self.safe = sc.hotspots.safe_intensity
        self.minutes = np.arange(self.T + 1) * sc.time.dt_s / 60.0
        self.vmax = max(float(self.intensity.max()), 1.0)
        # unchecked spread grows intensity geometrically (1e16 after 500 min): a linear scale would
        # then show every other hotspot as zero, so switch colours and the time panel to log
        self.log = self.vmax > 100 * max(float(self.lay.intensity.max()), 1.0)
        self.agg = self.intensity.sum(axis=1)
        self.active = (self.intensity > self.safe).sum(axis=1)
        self.n_drops = np.concatenate([[0], np.cumsum((self.drops[1:] >= 0).sum(axis=1))])
        self.water_t, self.fuel_t = h["water_t"], h["fuel_t"]
        # segments t-1 -> t of every UAV, coloured by the status during step t
        self.segs = np.stack([self.xy[:-1], self.xy[1:]], axis=2)  # (T, N, 2, 2)
        self.seg_status = self.status[1:]
        # the zoom covers every hotspot of the episode, so it stays fixed across frames, padded by
        # 3 km scaled like every layout distance (side / 100 km)
        hx = self.hot_xy
        cx, cy = (hx.min(0) + hx.max(0)) / 2
        half = max(np.ptp(hx[:, 0]), np.ptp(hx[:, 1])) / 2 + 3.0 * self.side / 100.0
        self.zoom = (cx - half, cx + half, cy - half, cy + half)


def _scale_bar_km(side: float) -> float:
    """Largest of 1, 2.5, 5 x 10^k not above a fifth of the side (10 km on 100 km, 50 on 250)."""
    e = 10 ** math.floor(math.log10(side / 5))
    return max(m * e for m in (1, 2.5, 5) if m * e <= side / 5)


def _draw(ep: _Episode, s: int, path: Path, marker: bool = False, keep: list | None = None) -> str:
    fig = Figure(figsize=(14, 7.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.035, 0.07, 0.45, 0.84])
    zx = fig.add_axes([0.54, 0.41, 0.25, 0.50])
    tx = fig.add_axes([0.54, 0.07, 0.40, 0.25])
    norm = LogNorm(max(ep.safe, 1.0), ep.vmax) if ep.log else Normalize(0.0, ep.vmax)
    statuses = _draw_airspace(ep, s, ax, norm, full=True)
    _draw_airspace(ep, s, zx, norm, full=False)
    cax = fig.add_axes([0.795, 0.41, 0.008, 0.50])
    cbar = fig.colorbar(ScalarMappable(norm, CMAP), cax=cax)
    cbar.set_label("intensity" + (" (log scale)" if ep.log else ""), fontsize=9)
    cbar.ax.tick_params(labelsize=8)
    _draw_time(ep, s, tx, marker)
    fig.legend(handles=_legend(ep, statuses), loc="upper left", bbox_to_anchor=(0.855, 0.915),
               fontsize=8, frameon=False, title="legend", title_fontsize=9)
    appeared = int((ep.appear <= s).sum())
    end = " (timed out)" if s == ep.T and ep.m.get("timed_out") else ""
    fig.suptitle(f"{ep.sc.name} | seed {ep.m['seed']} | {ep.m['method']} | t = {ep.minutes[s]:.1f} min "
                 f"(step {s}/{ep.T}){end} | drops {ep.n_drops[s]} | water {ep.water_t[s]:.0f} t | "
                 f"fuel {ep.fuel_t[s]:.2f} t | active hotspots {int(ep.active[s])}/{appeared}", fontsize=12)
    fig.savefig(path)
    if keep is None:
        fig.clf()
    else:
        keep.append(fig)
    return str(path)


def _draw_airspace(ep: _Episode, s: int, ax, norm, full: bool) -> set:
    """The map (full=True) or the fire zoom at step s; returns the statuses drawn in tracks."""
    lay, side = ep.lay, ep.side
    x0, x1, y0, y1 = (-0.02 * side, 1.02 * side, -0.02 * side, 1.02 * side) if full else ep.zoom
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=8)
    nofly = np.ma.masked_equal(ep.raster, 0)  # row = y cell, col = x cell
    ax.imshow(nofly, origin="lower", extent=[0, side, 0, side], cmap="Greys", vmin=0, vmax=1.6,
              alpha=0.45, interpolation="nearest", zorder=0)
    for poly in lay.polygons:
        ax.add_patch(Polygon(poly, closed=True, fill=False, edgecolor="0.35", lw=0.8, zorder=1))
    # tracks up to s as one LineCollection (fast for thousands of steps x tens of UAVs)
    segs = ep.segs[:s].reshape(-1, 2, 2)
    st = ep.seg_status[:s].reshape(-1)
    moving = np.any(segs[:, 0] != segs[:, 1], axis=1)
    colors = np.array([STATUS_COLORS[n] for n in C.STATUS_NAMES], dtype=object)
    ax.add_collection(LineCollection(segs[moving], colors=list(colors[st[moving]]), linewidths=0.9,
                                     alpha=0.7 if full else 0.45, zorder=2))
    fs = 8 if full else 7
    # bases and water sources (hollow below the quality threshold: unusable)
    ax.scatter(*lay.bases.T, marker="s", s=150, c="0.85", edgecolors="k", zorder=4)  # light: parked UAVs show
    usable = lay.quality >= ep.sc.water.quality_threshold
    ax.scatter(*lay.sources.T, marker="o", s=110, c=np.where(usable, "tab:blue", "none"),
               edgecolors="tab:blue", linewidths=1.5, zorder=4)
    # drops up to s, at the dropping UAV's position
    t_d, i_d = np.nonzero(ep.drops[1:s + 1] >= 0)
    if t_d.size:
        ax.scatter(*ep.xy[t_d + 1, i_d].T, marker="*", s=40 if full else 70, c="tab:blue",
                   edgecolors="white", linewidths=0.3, zorder=5)
    # hotspots that have appeared by s: active sized/coloured by intensity, extinguished as x
    I = ep.intensity[s]
    here = ep.appear <= s
    act, out = here & (I > ep.safe), here & (I <= ep.safe)
    size = 12 + (60 if full else 100) * np.clip(norm(I[act]), 0, 1)
    ax.scatter(*ep.hot_xy[act].T, s=size, c=I[act], cmap=CMAP, norm=norm,
               edgecolors="darkred", linewidths=0.6, zorder=6)
    ax.scatter(*ep.hot_xy[out].T, marker="x", s=14 if full else 25, c="k", linewidths=1, zorder=6)
    # UAVs now, coloured by status
    xy, stat = ep.xy[s], ep.status[s]
    ax.scatter(*xy.T, marker="^", s=45 if full else 60, c=list(colors[stat]), edgecolors="k",
               linewidths=0.6, zorder=7)
    # labels, placed greedily so they neither overlap each other nor cover a marker
    lab = _Labels(ax, [(lay.bases, 9), (lay.sources, 8), (ep.hot_xy[here], 4), (xy, 5)])
    if full:
        for m, (x, y) in enumerate(lay.bases):
            lab.add(x, y, f"B{m + 1}", fs + 1, fontweight="bold")
        for w, (x, y) in enumerate(lay.sources):
            lab.add(x, y, f"W{w + 1} Q={lay.quality[w]:.2f}", fs, color="tab:blue")
        zx0, zx1, zy0, zy1 = ep.zoom  # outline only: connector lines would cross the whole map
        ax.add_patch(Rectangle((zx0, zy0), zx1 - zx0, zy1 - zy0, fill=False, ec="0.3", lw=0.8, ls="--",
                               zorder=3))
        lab.add(zx0, zy1, "zoom", 7, color="0.3", skip=True)
    groups: dict = {}  # UAVs sharing a spot (e.g. parked at a base) get one label
    grid = 0.004 * (x1 - x0)
    for i, (x, y) in enumerate(xy):
        if x0 <= x <= x1 and y0 <= y <= y1:
            groups.setdefault((round(x / grid), round(y / grid)), []).append(i)
    for ids in groups.values():
        run = ids == list(range(ids[0], ids[-1] + 1))
        text = str(ids[0]) if len(ids) == 1 else f"{ids[0]}-{ids[-1]}" if run else ",".join(map(str, ids))
        lab.add(*xy[ids[0]], text, fs - 1)
    if not full:  # intensities, strongest first, where there is room
        for k in sorted(np.flatnonzero(act), key=lambda k: -I[k]):
            lab.add(*ep.hot_xy[k], _fmt(I[k]), 6.5, color="darkred", skip=True)
        ax.set_title("fire zoom (intensity labels)", fontsize=9)
        return set()
    ax.set_xlabel("x [km]")
    ax.set_ylabel("y [km]")
    bar = _scale_bar_km(side)
    bx, by = _free_corner(ep, bar)
    ax.plot([bx, bx + bar], [by, by], color="k", lw=3, zorder=9, solid_capstyle="butt")
    ax.text(bx + bar / 2, by + 0.012 * side, f"{bar:g} km", ha="center", va="bottom", fontsize=8, zorder=9)
    return {C.STATUS_NAMES[v] for v in np.unique(np.concatenate([st[moving], stat]))}


def _fmt(v: float) -> str:
    return f"{v:.0f}" if v < 1e5 else f"{v:.1e}".replace("e+", "e")


class _Labels:
    """Greedy label placement in display pixels: each label takes the first free candidate offset."""
    OFFSETS = [(5, 4), (5, -4), (-5, 4), (-5, -4), (0, 9), (0, -9), (10, 0), (-10, 0)]  # points

    def __init__(self, ax, keep_clear):
        ax.apply_aspect()  # so transData is final before we measure
        self.ax, self.tr, self.px = ax, ax.transData, ax.figure.dpi / 72
        self.frame = ax.bbox.extents
        self.boxes = [(X - r * self.px, Y - r * self.px, X + r * self.px, Y + r * self.px)
                      for pts, r in keep_clear for X, Y in self.tr.transform(np.reshape(pts, (-1, 2)))]

    def add(self, x, y, text, fs, skip=False, **kw):
        X, Y = self.tr.transform((x, y))
        w, h = (0.62 * len(text) * fs + 3) * self.px, (1.25 * fs + 2) * self.px
        for first, (dx, dy) in enumerate(self.OFFSETS):
            bx = X + dx * self.px - (w if dx < 0 else w / 2 if dx == 0 else 0)
            by = Y + dy * self.px - (h if dy < 0 else h / 2 if dy == 0 else 0)
            box = (bx, by, bx + w, by + h)
            f = self.frame
            inside = f[0] <= box[0] and box[2] <= f[2] and f[1] <= box[1] and box[3] <= f[3]
            if inside and not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                                  for b in self.boxes):
                break
        else:
            if skip:
                return
            dx, dy = self.OFFSETS[0]
        self.boxes.append(box)
        self.ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=fs,
                         ha="left" if dx > 0 else "right" if dx < 0 else "center",
                         va="bottom" if dy > 0 else "top" if dy < 0 else "center", zorder=8,
                         bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.6), **kw)


def _free_corner(ep: _Episode, bar: float) -> tuple:
    """Left end of the scale bar, in the corner with the fewest sites nearby."""
    side, lay = ep.side, ep.lay
    sites = np.concatenate([lay.bases, lay.sources, ep.hot_xy])
    corners = [(0.04 * side, 0.03 * side), (0.96 * side - bar, 0.03 * side),
               (0.04 * side, 0.95 * side), (0.96 * side - bar, 0.95 * side)]

    def crowd(c):
        d = np.hypot(sites[:, 0] - (c[0] + bar / 2), sites[:, 1] - c[1])
        return np.sum(d < 0.2 * side) + 1e-3 * np.sum(1 / (d + 1))
    return min(corners, key=crowd)


def _draw_time(ep: _Episode, s: int, ax, marker: bool) -> None:
    ax.plot(ep.minutes, ep.agg, color="tab:red", lw=1.3)
    ax.set_xlabel("time [min]", fontsize=9)
    ax.set_ylabel("aggregate intensity" + (" (log)" if ep.log else ""), color="tab:red", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.set_xlim(0, max(ep.minutes[-1], 1e-9))
    if ep.log:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)
    tw = ax.twinx()
    tw.step(ep.minutes, ep.active, where="post", color="tab:blue", lw=1.1)
    tw.set_ylabel(f"active hotspots (I > {ep.safe:g})", color="tab:blue", fontsize=9)
    tw.set_ylim(0, max(int(ep.active.max()), 1) * 1.1)
    tw.tick_params(labelsize=8)
    if marker:
        ax.axvline(ep.minutes[s], color="k", ls="--", lw=1)
    ax.grid(alpha=0.3)


def _legend(ep: _Episode, statuses: set) -> list:
    def mk(marker, label, fc, ec="k", ms=8):
        return Line2D([], [], ls="none", marker=marker, ms=ms, mfc=fc, mec=ec, label=label)

    handles = [mk("s", "base", "0.85", ms=9), mk("o", "water source", "tab:blue", "tab:blue"),
               mk("o", f"source Q < {ep.sc.water.quality_threshold:g}", "none", "tab:blue"),
               mk("o", "active hotspot", CMAP(0.6), "darkred"), mk("x", "extinguished", "k", "k", ms=6),
               mk("*", "water drop", "tab:blue", "white", ms=10), mk("^", "UAV (label = index)", "white")]
    handles += [Line2D([], [], color=STATUS_COLORS[n], lw=2.5, label=n.replace("_", " "))
                for n in C.STATUS_NAMES if n in statuses]
    return handles
