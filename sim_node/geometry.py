"""Airspace geometry, compiled with numba: no-fly polygons, the 100 m raster, planned paths.

No-fly zones are convex polygons (counter-clockwise). The raster marks a cell no-fly when its centre
lies inside a polygon; it is what *direct* flight is checked against. *Planned* flight takes the
exact shortest path around the polygons inflated by one cell (so a planned path never touches a
no-fly cell: a point one cell from a polygon lies in a cell whose centre is outside it), found on
the visibility graph of the inflated vertices. That graph is built once per layout (all-pairs
shortest paths over at most a few dozen vertices), so a query costs two visibility sweeps.

Written by hand because no library offers an exact any-angle shortest path that numba can call
from inside the step kernel; grid A* (tcod, pyastar2d) is 8-connected and costs ~21 ms per query
on 1000 x 1000 cells with tcod (`bench/bench_grid.py`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Polygon test tolerance, km: a segment must pass this far inside a polygon to count as crossing
# it, so paths that run along an inflated edge or touch a vertex are not blocked by rounding.
EPS_KM = 1e-7
INF = np.inf


@njit(cache=True)
def segment_crosses_polygon(ax, ay, bx, by, poly, nv):
    """True when segment a-b passes through the interior of convex CCW polygon `poly[:nv]`."""
    dx = bx - ax
    dy = by - ay
    length = math.sqrt(dx * dx + dy * dy)
    t_in = 0.0
    t_out = 1.0
    for i in range(nv):
        px = poly[i, 0]
        py = poly[i, 1]
        j = i + 1 if i + 1 < nv else 0
        ex = poly[j, 0] - px
        ey = poly[j, 1] - py
        el = math.sqrt(ex * ex + ey * ey)
        if el == 0.0:
            continue
        # outward unit normal of a CCW edge; inside means n.(x - p) <= -EPS
        nx = ey / el
        ny = -ex / el
        num = nx * (ax - px) + ny * (ay - py) + EPS_KM
        den = nx * dx + ny * dy
        if abs(den) < 1e-15:
            if num > 0.0:
                return False
            continue
        t = -num / den
        if den < 0.0:
            if t > t_in:
                t_in = t
        else:
            if t < t_out:
                t_out = t
        if t_in >= t_out:
            return False
    if length == 0.0:
        return t_in <= t_out
    return (t_out - t_in) * length > EPS_KM


@njit(cache=True)
def point_in_polygon(x, y, poly, nv):
    """Strictly inside convex CCW polygon."""
    for i in range(nv):
        j = i + 1 if i + 1 < nv else 0
        ex = poly[j, 0] - poly[i, 0]
        ey = poly[j, 1] - poly[i, 1]
        if ex * (y - poly[i, 1]) - ey * (x - poly[i, 0]) <= 0.0:
            return False
    return True


@njit(cache=True)
def point_polygon_distance(x, y, poly, nv):
    """Distance from a point to a convex polygon (0 inside)."""
    if point_in_polygon(x, y, poly, nv):
        return 0.0
    best = INF
    for i in range(nv):
        j = i + 1 if i + 1 < nv else 0
        ax = poly[i, 0]
        ay = poly[i, 1]
        ex = poly[j, 0] - ax
        ey = poly[j, 1] - ay
        ee = ex * ex + ey * ey
        t = 0.0 if ee == 0.0 else ((x - ax) * ex + (y - ay) * ey) / ee
        t = min(1.0, max(0.0, t))
        qx = ax + t * ex - x
        qy = ay + t * ey - y
        d = math.sqrt(qx * qx + qy * qy)
        if d < best:
            best = d
    return best


@njit(cache=True)
def inflate_polygon(poly, nv, margin, out):
    """Mitered outward offset of a convex CCW polygon by `margin` into `out`."""
    for i in range(nv):
        h = i - 1 if i > 0 else nv - 1
        j = i + 1 if i + 1 < nv else 0
        # unit outward normals of the edges before and after vertex i
        e1x = poly[i, 0] - poly[h, 0]
        e1y = poly[i, 1] - poly[h, 1]
        l1 = math.sqrt(e1x * e1x + e1y * e1y)
        e2x = poly[j, 0] - poly[i, 0]
        e2y = poly[j, 1] - poly[i, 1]
        l2 = math.sqrt(e2x * e2x + e2y * e2y)
        n1x = e1y / l1
        n1y = -e1x / l1
        n2x = e2y / l2
        n2y = -e2x / l2
        bx = n1x + n2x
        by = n1y + n2y
        bl = math.sqrt(bx * bx + by * by)
        bx /= bl
        by /= bl
        cos_half = bx * n1x + by * n1y
        out[i, 0] = poly[i, 0] + bx * margin / cos_half
        out[i, 1] = poly[i, 1] + by * margin / cos_half


@njit(cache=True)
def segment_clear(ax, ay, bx, by, polys, poly_n, n_poly):
    for p in range(n_poly):
        if segment_crosses_polygon(ax, ay, bx, by, polys[p], poly_n[p]):
            return False
    return True


@njit(cache=True)
def build_visibility_graph(inflated, poly_n, n_poly, nodes, node_ok, dist, nxt):
    """Nodes = inflated vertices not inside another inflated polygon; all-pairs shortest paths.

    Returns the node count. `dist[i, j]` is the shortest obstacle-free length between nodes i and j
    and `nxt[i, j]` the node after i on that path (-1: unreachable)."""
    n = 0
    for p in range(n_poly):
        for v in range(poly_n[p]):
            nodes[n, 0] = inflated[p, v, 0]
            nodes[n, 1] = inflated[p, v, 1]
            ok = True
            for q in range(n_poly):
                if q != p and point_in_polygon(nodes[n, 0], nodes[n, 1], inflated[q], poly_n[q]):
                    ok = False
                    break
            node_ok[n] = ok
            n += 1
    for i in range(n):
        for j in range(n):
            dist[i, j] = 0.0 if i == j else INF
            nxt[i, j] = j if i == j else -1
    for i in range(n):
        if not node_ok[i]:
            continue
        for j in range(i + 1, n):
            if not node_ok[j]:
                continue
            if segment_clear(nodes[i, 0], nodes[i, 1], nodes[j, 0], nodes[j, 1], inflated, poly_n, n_poly):
                d = math.hypot(nodes[i, 0] - nodes[j, 0], nodes[i, 1] - nodes[j, 1])
                dist[i, j] = d
                dist[j, i] = d
                nxt[i, j] = j
                nxt[j, i] = i
    for k in range(n):
        for i in range(n):
            dik = dist[i, k]
            if dik == INF:
                continue
            for j in range(n):
                d = dik + dist[k, j]
                if d < dist[i, j]:
                    dist[i, j] = d
                    nxt[i, j] = nxt[i, k]
    return n


@njit(cache=True)
def shortest_path(ax, ay, bx, by, inflated, poly_n, n_poly, nodes, node_ok, n_nodes, dist, nxt, out_wp):
    """Shortest planned path a -> b. Writes waypoints (excluding a, including b) into `out_wp`.

    Returns (length_km, n_waypoints); length is inf and n_waypoints 0 when b cannot be reached."""
    if segment_clear(ax, ay, bx, by, inflated, poly_n, n_poly):
        out_wp[0, 0] = bx
        out_wp[0, 1] = by
        return math.hypot(bx - ax, by - ay), 1
    best = INF
    best_i = -1
    best_j = -1
    da = np.full(n_nodes, INF)
    db = np.full(n_nodes, INF)
    for i in range(n_nodes):
        if node_ok[i]:
            if segment_clear(ax, ay, nodes[i, 0], nodes[i, 1], inflated, poly_n, n_poly):
                da[i] = math.hypot(nodes[i, 0] - ax, nodes[i, 1] - ay)
            if segment_clear(nodes[i, 0], nodes[i, 1], bx, by, inflated, poly_n, n_poly):
                db[i] = math.hypot(bx - nodes[i, 0], by - nodes[i, 1])
    for i in range(n_nodes):
        if da[i] == INF:
            continue
        for j in range(n_nodes):
            if db[j] == INF:
                continue
            d = da[i] + dist[i, j] + db[j]
            if d < best:
                best = d
                best_i = i
                best_j = j
    if best_i < 0:
        return INF, 0
    k = _write_chain(nodes, nxt, best_i, best_j, out_wp)
    out_wp[k, 0] = bx
    out_wp[k, 1] = by
    return best, k + 1


@njit(cache=True)
def _write_chain(nodes, nxt, first, last, out_wp):
    """Write the graph nodes first -> ... -> last (following nxt) into out_wp; return the count."""
    k = 0
    i = first
    while True:
        out_wp[k, 0] = nodes[i, 0]
        out_wp[k, 1] = nodes[i, 1]
        k += 1
        if i == last:
            return k
        i = nxt[i, last]


@njit(cache=True)
def rasterize(polys, poly_n, n_poly, cell_km, raster):
    """Mark cells whose centre is strictly inside any polygon (raster[row=y, col=x])."""
    g_rows, g_cols = raster.shape
    raster[:, :] = 0
    for p in range(n_poly):
        nv = poly_n[p]
        x0 = polys[p, 0, 0]
        x1 = x0
        y0 = polys[p, 0, 1]
        y1 = y0
        for v in range(1, nv):
            x0 = min(x0, polys[p, v, 0])
            x1 = max(x1, polys[p, v, 0])
            y0 = min(y0, polys[p, v, 1])
            y1 = max(y1, polys[p, v, 1])
        c0 = max(0, int(x0 / cell_km) - 1)
        c1 = min(g_cols - 1, int(x1 / cell_km) + 1)
        r0 = max(0, int(y0 / cell_km) - 1)
        r1 = min(g_rows - 1, int(y1 / cell_km) + 1)
        for r in range(r0, r1 + 1):
            cy = (r + 0.5) * cell_km
            for c in range(c0, c1 + 1):
                if point_in_polygon((c + 0.5) * cell_km, cy, polys[p], nv):
                    raster[r, c] = 1


@njit(cache=True)
def raster_at(raster, cell_km, x, y):
    r = int(math.floor(y / cell_km))
    c = int(math.floor(x / cell_km))
    if r < 0 or c < 0 or r >= raster.shape[0] or c >= raster.shape[1]:
        return False
    return raster[r, c] != 0


@njit(cache=True)
def count_nofly_entries(raster, cell_km, ax, ay, bx, by, inside):
    """Visit every cell segment a-b crosses, in order (Amanatides-Woo traversal); return
    (entries from a free cell into a no-fly cell, whether b's cell is no-fly). `inside` is the
    state of a's cell carried from the previous segment."""
    c = int(math.floor(ax / cell_km))
    r = int(math.floor(ay / cell_km))
    c_end = int(math.floor(bx / cell_km))
    r_end = int(math.floor(by / cell_km))
    dx = bx - ax
    dy = by - ay
    step_c = 1 if dx > 0 else -1
    step_r = 1 if dy > 0 else -1
    if dx != 0.0:
        t_x = ((c + (1 if dx > 0 else 0)) * cell_km - ax) / dx
        dt_x = cell_km / abs(dx)
    else:
        t_x = INF
        dt_x = INF
    if dy != 0.0:
        t_y = ((r + (1 if dy > 0 else 0)) * cell_km - ay) / dy
        dt_y = cell_km / abs(dy)
    else:
        t_y = INF
        dt_y = INF
    entries = 0
    for _ in range(abs(c_end - c) + abs(r_end - r)):
        if t_x < t_y:
            c += step_c
            t_x += dt_x
        else:
            r += step_r
            t_y += dt_y
        now = 0 <= r < raster.shape[0] and 0 <= c < raster.shape[1] and raster[r, c] != 0
        if now and not inside:
            entries += 1
        inside = now
    return entries, inside


@njit(cache=True)
def build_site_tables(sites, known, fresh, inflated, poly_n, n_poly, nodes, node_ok, n_nodes, dist,
                      site_see, site_node, site_first, site_dist, site_clear):
    """Shortest paths between fixed sites (bases, sources, hotspots).

    `site_see[a, i]`: straight distance from site a to node i if visible, else inf;
    `site_node[a, j]`: shortest distance from site a to node j, first node `site_first[a, j]`;
    `site_dist[a, c]` / `site_clear[a, c]`: shortest distance between sites, and whether the
    straight line is free. Rows of `fresh` sites are (re)computed, and every pair of `known` sites
    that involves one. The simulator fills all sites at reset; an agent adds hotspots as they
    appear. A pair's entries depend only on its two sites, so both get identical numbers."""
    n_sites = sites.shape[0]
    for a in range(n_sites):
        if not fresh[a]:
            continue
        for i in range(n_nodes):
            site_see[a, i] = INF
            if node_ok[i] and segment_clear(sites[a, 0], sites[a, 1], nodes[i, 0], nodes[i, 1],
                                            inflated, poly_n, n_poly):
                site_see[a, i] = math.hypot(nodes[i, 0] - sites[a, 0], nodes[i, 1] - sites[a, 1])
        for j in range(n_nodes):
            best = INF
            first = -1
            for i in range(n_nodes):
                d = site_see[a, i] + dist[i, j]
                if d < best:
                    best = d
                    first = i
            site_node[a, j] = best
            site_first[a, j] = first
    for a in range(n_sites):
        if not known[a]:
            continue
        for c in range(n_sites):
            if not known[c] or not (fresh[a] or fresh[c]):
                continue
            clear = segment_clear(sites[a, 0], sites[a, 1], sites[c, 0], sites[c, 1], inflated,
                                  poly_n, n_poly)
            site_clear[a, c] = clear
            if clear:
                site_dist[a, c] = math.hypot(sites[c, 0] - sites[a, 0], sites[c, 1] - sites[a, 1])
            else:
                best = INF
                for j in range(n_nodes):
                    d = site_node[a, j] + site_see[c, j]
                    if d < best:
                        best = d
                site_dist[a, c] = best


@njit(cache=True)
def site_path(a, c, sites, nodes, n_nodes, nxt, site_see, site_node, site_first, site_dist,
              site_clear, out_wp):
    """Waypoints of the shortest path from site a to site c (from the tables); (length, count)."""
    if site_clear[a, c]:
        out_wp[0, 0] = sites[c, 0]
        out_wp[0, 1] = sites[c, 1]
        return site_dist[a, c], 1
    best = INF
    best_j = -1
    for j in range(n_nodes):
        d = site_node[a, j] + site_see[c, j]
        if d < best:
            best = d
            best_j = j
    if best_j < 0:
        return INF, 0
    k = _write_chain(nodes, nxt, site_first[a, best_j], best_j, out_wp)
    out_wp[k, 0] = sites[c, 0]
    out_wp[k, 1] = sites[c, 1]
    return best, k + 1
