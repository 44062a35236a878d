"""The paper's slot order, shared by every level's observation builder (paper §3.2): hotspots by
descending priority, then descending intensity, then ascending distance. The BA orders its UAVs
with the same comparator (available, fuel: descending; distance: ascending)."""

from __future__ import annotations

from numba import njit

import sim_node  # noqa: F401  (sets numba's cache folder before anything compiles)


@njit(cache=True)
def _less(pa, ia, da, pb, ib, db):
    if pa != pb:
        return pa > pb
    if ia != ib:
        return ia > ib
    return da < db


@njit(cache=True)
def hotspot_order(ids, priority, intensity, dist):
    """Sort ids in place by (priority desc, intensity desc, distance asc), each indexed by id
    (insertion sort: at most a few dozen entries)."""
    for a in range(1, ids.shape[0]):
        k = ids[a]
        c = a - 1
        while c >= 0 and _less(priority[k], intensity[k], dist[k], priority[ids[c]],
                               intensity[ids[c]], dist[ids[c]]):
            ids[c + 1] = ids[c]
            c -= 1
        ids[c + 1] = k
