"""Per-seed layouts: bases, water sources, hotspots, scheduled arrivals and no-fly zones.

Everything here is drawn at reset from the `layout` stream of the seed, by rejection sampling under
the distance rules of the scenario (paper §5.1.2), each distance scaled by map side / 100 km.
Nothing drawn here ever depends on the policy, so every method faces the identical instance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from sim_node import geometry
from sim_node.scenario import Scenario

ZONE_VERTICES = 8
STREAM_LAYOUT = 1  # per-step streams (spread, failure, wind) live in sim_node.rng


class LayoutError(RuntimeError):
    """No layout satisfying the scenario's distance rules was found: the rules are infeasible."""


@dataclass
class Airspace:
    """No-fly polygons packed for the kernels, their inflated copies and the visibility graph."""
    polys: np.ndarray      # (P, V, 2) original polygons (raster and rendering)
    inflated: np.ndarray   # (P, V, 2) inflated by one cell (planned flight)
    poly_n: np.ndarray     # (P,) vertices used per polygon
    n_poly: int
    nodes: np.ndarray      # (P*V, 2)
    node_ok: np.ndarray    # (P*V,) bool
    n_nodes: int
    dist: np.ndarray       # (P*V, P*V) all-pairs shortest node distances
    nxt: np.ndarray        # (P*V, P*V) next node on those paths

    def path(self, a, b, planned: bool = True):
        """(length_km, waypoints) of the flight a -> b; waypoints exclude a."""
        if not planned:
            return float(np.hypot(*(np.asarray(b) - np.asarray(a)))), np.asarray([b], float)
        wp = np.zeros((self.nodes.shape[0] + 2, 2))
        length, n = geometry.shortest_path(float(a[0]), float(a[1]), float(b[0]), float(b[1]),
                                           self.inflated, self.poly_n, self.n_poly, self.nodes,
                                           self.node_ok, self.n_nodes, self.dist, self.nxt, wp)
        return length, wp[:n].copy()


def build_airspace(polygons: list[np.ndarray], max_polys: int, margin_km: float) -> Airspace:
    nv = ZONE_VERTICES
    max_polys = max(1, max_polys, len(polygons))
    polys = np.zeros((max_polys, nv, 2))
    inflated = np.zeros((max_polys, nv, 2))
    poly_n = np.zeros(max_polys, np.int64)
    for p, poly in enumerate(polygons):
        polys[p, : len(poly)] = poly
        poly_n[p] = len(poly)
        geometry.inflate_polygon(polys[p], len(poly), margin_km, inflated[p])
    nn = max_polys * nv
    nodes = np.zeros((nn, 2))
    node_ok = np.zeros(nn, np.bool_)
    dist = np.zeros((nn, nn))
    nxt = np.zeros((nn, nn), np.int64)
    n_nodes = geometry.build_visibility_graph(inflated, poly_n, len(polygons), nodes, node_ok, dist, nxt)
    return Airspace(polys, inflated, poly_n, len(polygons), nodes, node_ok, n_nodes, dist, nxt)


@dataclass
class Layout:
    bases: np.ndarray          # (M, 2) km
    sources: np.ndarray        # (S, 2) km
    quality: np.ndarray        # (S,)
    hotspots: np.ndarray       # (H, 2) km, initial ones first, then arrivals in arrival order
    intensity: np.ndarray      # (H,) at appearance
    priority: np.ndarray       # (H,) int 1..10
    appear_step: np.ndarray    # (H,) int, 0 for the initial hotspots
    fire_core: np.ndarray      # (2,) km
    polygons: list[np.ndarray]  # each (V, 2) convex, counter-clockwise, km
    airspace: Airspace


def _rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), STREAM_LAYOUT])))


def _ellipse(rng, centre, radius) -> np.ndarray:
    a = radius
    b = radius * rng.uniform(0.5, 1.0)
    rot = rng.uniform(0, 2 * math.pi)
    phase = rng.uniform(0, 2 * math.pi / ZONE_VERTICES)
    ang = phase + np.arange(ZONE_VERTICES) * 2 * math.pi / ZONE_VERTICES
    x = a * np.array([math.cos(t) for t in ang])
    y = b * np.array([math.sin(t) for t in ang])
    c, s = math.cos(rot), math.sin(rot)
    rotated = [(_fma(yi, -s, xi * c), _fma(yi, c, xi * s)) for xi, yi in zip(x, y)]
    return centre + np.array(rotated)


def _fma(a: float, b: float, c: float) -> float:
    """a * b + c rounded once, in exact rationals. The rotation was a BLAS product, whose kernel
    (picked by CPU) rounds differently, and a vertex 1 ulp off changes the episode; this is what the
    AVX2 kernel computed, so the layouts (and the figures measured on them) stay, now on any CPU.
    Scalar libm cos/sin for the same reason: numpy's SIMD ones are picked by CPU too."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def _rectangle(centre, length, width, heading) -> np.ndarray:
    u = np.array([math.cos(heading), math.sin(heading)])
    v = np.array([-u[1], u[0]])
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]  # CCW in (u, v)
    return np.array([centre + 0.5 * (i * length * u + j * width * v) for i, j in corners])


def _clearance_ok(poly: np.ndarray, points: np.ndarray, clearance: float) -> bool:
    return all(geometry.point_polygon_distance(p[0], p[1], poly, len(poly)) > clearance for p in points)


def sample_layout(sc: Scenario, seed: int, max_tries: int = 2000) -> Layout:
    rng = _rng(seed)
    k = sc.scale
    side = sc.map.side_km
    for _ in range(max_tries):
        core = np.array([rng.uniform(*sc.hotspots.fire_core_region_km[0]),
                         rng.uniform(*sc.hotspots.fire_core_region_km[1])]) * k
        bases = _sample_bases(sc, rng, core)
        if bases is None:
            continue
        sources = _sample_sources(sc, rng, core, bases)
        if sources is None:
            continue
        hot = _fire_front(sc, rng, core)
        polygons = _sample_obstacles(sc, rng, core, np.concatenate([bases, sources, hot]))
        arrivals = _sample_arrivals(sc, rng, core, polygons)
        if arrivals is None:
            continue
        n0, na = sc.hotspots.initial, sc.n_arrivals
        quality = rng.uniform(*sc.water.quality, size=sc.water.count)
        intensity = np.concatenate([rng.uniform(*sc.hotspots.intensity_initial, size=n0),
                                    rng.uniform(*sc.hotspots.intensity_arrival, size=na)])
        priority = rng.integers(sc.hotspots.priority[0], sc.hotspots.priority[1] + 1, size=n0 + na)
        appear = np.concatenate([np.zeros(n0, np.int64),
                                 sc.arrival_every_steps * np.arange(1, na + 1, dtype=np.int64)])
        hotspots = np.concatenate([hot, arrivals]) if na else hot
        if np.any(hotspots < 0) or np.any(hotspots > side):
            continue
        airspace = build_airspace(polygons, sc.nofly.zones + sc.nofly.ravines, sc.map.cell_m / 1000)
        if not _all_reachable(airspace, bases, sources, hotspots):
            continue
        return Layout(bases, sources, quality, hotspots, intensity, priority.astype(np.int64),
                      appear, core, polygons, airspace)
    raise LayoutError(f"scenario {sc.name!r}: no layout met the distance rules in {max_tries} tries "
                      f"(seed {seed}); relax bases/water distances")


def _all_reachable(airspace, bases, sources, hotspots) -> bool:
    """Every leg of a sortie (base-source, source-hotspot, hotspot-base) has a planned path."""
    for a_set, b_set in ((bases, sources), (sources, hotspots), (hotspots, bases)):
        for a in a_set:
            for b in b_set:
                if not np.isfinite(airspace.path(a, b)[0]):
                    return False
    return True


def _sample_bases(sc, rng, core):
    k, side, m = sc.scale, sc.map.side_km, sc.n_bases
    for _ in range(200):
        s = rng.uniform(0, 4 * side, size=m)
        edge, off = np.floor_divide(s, side), np.mod(s, side)
        pts = np.where(edge[:, None] == 0, np.stack([off, np.zeros(m)], 1),
              np.where(edge[:, None] == 1, np.stack([np.full(m, side), off], 1),
              np.where(edge[:, None] == 2, np.stack([side - off, np.full(m, side)], 1),
                       np.stack([np.zeros(m), side - off], 1))))
        d_core = np.linalg.norm(pts - core, axis=1)
        if d_core.min() < sc.bases.nearest_to_fire_min_km * k or d_core.max() <= sc.bases.farthest_to_fire_min_km * k:
            continue
        pair = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(m) * 1e9
        if pair.min() < sc.bases.min_pairwise_km * k:
            continue
        return pts
    return None


def _sample_sources(sc, rng, core, bases):
    """The water sources, one at a time from uniform candidates, under the distance rules as read
    (docs/assumptions.md, 'Calibration readings'): base_distance_km holds for every base-source pair,
    for each base's nearest source, or for each source's nearest base; the farthest source from the
    fire core lies in fire_distance_km (the first source is drawn there, the others within its top)."""
    k, side = sc.scale, sc.map.side_km
    lo, hi = (d * k for d in sc.water.base_distance_km)
    f_lo, f_hi = (d * k for d in sc.water.fire_distance_km)
    rule = sc.water.base_distance_rule
    sources = []
    for n in range(sc.water.count):
        cand = rng.uniform(0.02 * side, 0.98 * side, size=(4000, 2))
        d_b = np.linalg.norm(cand[:, None] - bases[None], axis=2)
        if rule == "every_pair":
            ok = (d_b.min(1) >= lo) & (d_b.max(1) <= hi)
        elif rule == "source_nearest":
            ok = (d_b.min(1) >= lo) & (d_b.min(1) <= hi)
        else:  # base_nearest: no source nearer than lo to any base; each base's nearest checked below
            ok = d_b.min(1) >= lo
        d_core = np.linalg.norm(cand - core, axis=1)
        ok &= (d_core <= f_hi) & ((d_core >= f_lo) if n == 0 else True)
        for prev in sources:  # distinct lakes, at least 2 km (scaled) apart
            ok &= np.linalg.norm(cand - prev, axis=1) >= 2 * k
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return None
        sources.append(cand[idx[0]])
    sources = np.array(sources)
    if rule == "base_nearest":
        nearest = np.linalg.norm(bases[:, None] - sources[None], axis=2).min(axis=1)
        if (nearest > hi).any():
            return None
    return sources


def _fire_front(sc, rng, core):
    """Main front plus a branch, total length fire_front_km (scaled), hotspots spaced along them."""
    k, n = sc.scale, sc.hotspots.initial
    length = rng.uniform(*sc.hotspots.fire_front_km) * k
    heading = rng.uniform(0, math.pi)
    n_main = max(1, math.ceil(0.65 * n))
    n_branch = n - n_main
    l_main = length * (0.65 if n_branch else 1.0)
    u = np.array([math.cos(heading), math.sin(heading)])
    t = np.linspace(-0.5, 0.5, n_main) * l_main
    pts = [core + ti * u for ti in t]
    if n_branch:
        bh = heading + rng.choice([-1, 1]) * rng.uniform(math.pi / 6, math.pi / 3)
        ub = np.array([math.cos(bh), math.sin(bh)])
        lb = length - l_main
        pts += [core + (i + 1) / n_branch * lb * ub for i in range(n_branch)]
    pts = np.array(pts)
    jitter = rng.normal(0, 0.15 * k, size=pts.shape)
    return pts + jitter


def _sample_obstacles(sc, rng, core, sites):
    """No-fly zones and ravines between the fire and the sites, clear of every site."""
    k = sc.scale
    clearance = sc.nofly.site_clearance_km * k
    polygons = []
    kinds = ["zone"] * sc.nofly.zones + ["ravine"] * sc.nofly.ravines
    for kind in kinds:
        for _ in range(100):
            target = sites[rng.integers(len(sites) - sc.hotspots.initial)]  # a base or a source
            to = target - core
            dist = math.sqrt(to[0] * to[0] + to[1] * to[1])  # not norm(): a BLAS dot, rounded by CPU
            if dist < 1e-9:
                continue
            u = to / dist
            r = rng.uniform(*sc.nofly.near_fire_km) * k
            r = min(r, 0.8 * dist)
            centre = core + r * u + rng.uniform(-3, 3) * k * np.array([-u[1], u[0]])
            if kind == "zone":
                poly = _ellipse(rng, centre, rng.uniform(*sc.nofly.zone_radius_km) * k)
            else:
                heading = math.atan2(u[1], u[0]) + math.pi / 2 + rng.uniform(-0.5, 0.5)
                poly = _rectangle(centre, rng.uniform(*sc.nofly.ravine_length_km) * k,
                                  rng.uniform(*sc.nofly.ravine_width_km) * k, heading)
            if _clearance_ok(poly, sites, clearance):
                polygons.append(poly)
                break
    return polygons


def _sample_arrivals(sc, rng, core, polygons):
    k, na = sc.scale, sc.n_arrivals
    if na == 0:
        return np.zeros((0, 2))
    radius = sc.hotspots.arrival_radius_km * k
    margin = sc.nofly.site_clearance_km * k * 0.5
    out = []
    for _ in range(na):
        for _ in range(200):
            r = radius * math.sqrt(rng.uniform())
            a = rng.uniform(0, 2 * math.pi)
            p = core + r * np.array([math.cos(a), math.sin(a)])
            if all(geometry.point_polygon_distance(p[0], p[1], poly, len(poly)) > margin for poly in polygons):
                out.append(p)
                break
        else:
            return None
    return np.array(out)
