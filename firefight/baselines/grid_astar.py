"""Exact shortest routes on the 8-connected no-fly grid: A* with jump-point pruning.

Moves cost SIDE (70) straight and DIAG (99) diagonally (DIAG / SIDE = 1.41429 against sqrt 2 =
1.41421). A diagonal move needs both cells beside it free: a route never slips between two no-fly
cells that touch at a corner. The octile distance is then an exact, consistent lower bound, so the
route A* returns is a shortest one.

Plain A* is slow on this grid: on open ground every staircase with the same numbers of straight and
diagonal moves is equally short, and once an obstacle makes the true route longer than the octile
bound, A* must expand that whole band of staircases, a large part of the grid for a long leg (tcod's
A* in `bench/bench_grid.py` shows the cost). Jump-point search (Harabor and Grastien, AAAI 2011 /
ICAPS 2014, the variant without corner cutting) keeps one canonical route per cell and puts on the
heap only the cells where a shortest route may turn: beside an obstacle corner, or in line with the
goal. A straight scan costs the blocked runs on three grid lines, not the cells it crosses: each row
and column is kept as its sorted runs of blocked cells (`_runs`). A leg for which one of the two
single-turn octile staircases is free (most legs) is answered by walking it, before any search.
Diagonal rays are cut into pieces of at most 64 cells, each a heap node, so rays heading away from
the goal wait behind better ones instead of running to the grid's edge.

Written by hand because the libraries pay for the whole grid on every query: tcod's A*
(`Pathfinder`) takes 11 ms per site-to-site query on the 600 x 600 small grid and 151 ms on the
large one, against 0.026 ms and 0.015 ms here, and one tcod `dijkstra2d` distance map takes 0.12 s
and 2.4 s (`bench/bench_grid.py --seeds 3`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

SIDE, DIAG = 70, 99
_G_BITS = 31  # heap key = f << 31 | (2^31 - 1 - g): smallest f first, then the deeper node
_RAY_STEPS = 64  # a diagonal ray longer than this becomes a heap node (it is resumed in f order)
_DIRS = np.array([[-1, 0], [1, 0], [0, -1], [0, 1], [-1, -1], [-1, 1], [1, -1], [1, 1]], np.int64)


@njit(cache=True)
def octile(r0, c0, r1, c1):
    dr, dc = abs(r1 - r0), abs(c1 - c0)
    return DIAG * min(dr, dc) + SIDE * (max(dr, dc) - min(dr, dc))


@njit(cache=True)
def _blocked_cells(flat, words):
    """Flat indices of the nonzero cells of `flat` (uint8), skipping eight zero cells at a time via
    `words` (the same memory as uint64): blocked cells are a few percent of the grid, so almost
    every word is zero and is passed over in one comparison."""
    n = 0
    for sweep in range(2):  # count, then fill in ascending order
        out = np.empty(n, np.int64)
        n = 0
        for w in range(words.size):
            if words[w] != 0:
                for i in range(8 * w, 8 * w + 8):
                    if flat[i]:
                        if sweep:
                            out[n] = i
                        n += 1
        for i in range(8 * words.size, flat.size):  # the cells after the last whole word
            if flat[i]:
                if sweep:
                    out[n] = i
                n += 1
    return out


@njit(cache=True)
def _runs(blocked_cells, rows, cols):
    """Blocked runs per row (first/last column) and per column (first/last row), CSR-packed, from
    the flat indices of the blocked cells in row-major order (a few percent of the grid)."""
    n = blocked_cells.size
    r_of, c_of = blocked_cells // cols, blocked_cells % cols
    # cells in column-major order: a counting sort by column keeps each column's rows ascending
    per_col = np.zeros(cols + 1, np.int64)
    for k in range(n):
        per_col[c_of[k] + 1] += 1
    col_start = np.cumsum(per_col)
    fill = col_start[:-1].copy()
    by_col = np.empty(n, np.int64)
    for k in range(n):
        by_col[fill[c_of[k]]] = k
        fill[c_of[k]] += 1
    out = []
    for line_of, along_of, order, n_lines in ((r_of, c_of, np.arange(n), rows), (c_of, r_of, by_col, cols)):
        ptr = np.zeros(n_lines + 1, np.int64)
        lo, hi = np.empty(n, np.int64), np.empty(n, np.int64)
        m = 0
        for j in range(n):
            k = order[j]
            if j > 0 and line_of[order[j - 1]] == line_of[k] and along_of[order[j - 1]] == along_of[k] - 1:
                hi[m - 1] = along_of[k]  # the run goes on
                continue
            lo[m], hi[m] = along_of[k], along_of[k]
            ptr[line_of[k] + 1] += 1
            m += 1
        out.append((np.cumsum(ptr), lo[:m].copy(), hi[:m].copy()))
    return out[0][0], out[0][1], out[0][2], out[1][0], out[1][1], out[1][2]


@njit(cache=True)
def _scan(ptr, lo, hi, line, pos, step, n_along, n_lines, goal_line, goal_pos):
    """Straight jump from cell `pos` of grid line `line`, moving `step` (+1 or -1) along it.

    Returns the position of the first jump point (the goal, or a cell with a forced neighbour: a
    blocked run on a neighbouring line ends just behind it), or -1 when the scan meets an
    obstacle or the edge first."""
    wall = n_along if step > 0 else -1  # first blocked position ahead (exclusive bound)
    for k in range(ptr[line], ptr[line + 1]):
        if step > 0:
            if lo[k] > pos:
                wall = lo[k]
                break
        elif hi[k] < pos:
            wall = hi[k]
        else:
            break
    best = -1
    if goal_line == line and (goal_pos - pos) * step > 0 and (wall - goal_pos) * step > 0:
        best = goal_pos
    for side in (line - 1, line + 1):
        if side < 0 or side >= n_lines:
            continue  # outside the grid counts as blocked throughout: no run ends there
        for k in range(ptr[side], ptr[side + 1]):
            if step > 0:
                x = hi[k] + 1
                if hi[k] >= pos and x < wall and (best < 0 or x < best):
                    best = x
            else:
                x = lo[k] - 1
                if lo[k] <= pos and x > wall and (best < 0 or x > best):
                    best = x
    return best


@njit(cache=True)
def _jump(blocked, runs, r, c, dr, dc, gr, gc):
    """The next jump point from (r, c) in direction (dr, dc), or (-1, -1)."""
    rows, cols = blocked.shape
    row_ptr, row_lo, row_hi, col_ptr, col_lo, col_hi = runs
    if dr == 0:
        x = _scan(row_ptr, row_lo, row_hi, r, c, dc, cols, rows, gr, gc)
        return (r, x) if x >= 0 else (-1, -1)
    if dc == 0:
        x = _scan(col_ptr, col_lo, col_hi, c, r, dr, rows, cols, gc, gr)
        return (x, c) if x >= 0 else (-1, -1)
    for _ in range(_RAY_STEPS):  # diagonal: step until a straight scan from the cell finds a jump point
        nr, nc = r + dr, c + dc
        if nr < 0 or nr >= rows or nc < 0 or nc >= cols or blocked[nr, nc] or blocked[r, nc] or blocked[nr, c]:
            return -1, -1
        r, c = nr, nc
        if (r == gr and c == gc) or _scan(row_ptr, row_lo, row_hi, r, c, dc, cols, rows, gr, gc) >= 0 \
                or _scan(col_ptr, col_lo, col_hi, c, r, dr, rows, cols, gc, gr) >= 0:
            return r, c
    return r, c  # a long ray stops here and waits on the heap; one heading away from the goal seldom resumes


@njit(cache=True)
def _push(keys, cells, n, key, cell):
    if n == keys.shape[0]:
        grown_k, grown_c = np.empty(2 * n, np.int64), np.empty(2 * n, np.int64)
        grown_k[:n], grown_c[:n] = keys, cells
        keys, cells = grown_k, grown_c
    i = n
    while i > 0:  # sift up
        up = (i - 1) // 2
        if keys[up] <= key:
            break
        keys[i], cells[i] = keys[up], cells[up]
        i = up
    keys[i], cells[i] = key, cell
    return keys, cells, n + 1


@njit(cache=True)
def _pop(keys, cells, n):
    cell = cells[0]
    n -= 1
    key, last = keys[n], cells[n]
    i = 0
    while True:  # sift the last entry down from the root
        child = 2 * i + 1
        if child >= n:
            break
        if child + 1 < n and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= key:
            break
        keys[i], cells[i] = keys[child], cells[child]
        i = child
    if n > 0:
        keys[i], cells[i] = key, last
    return cell, n


@njit(cache=True)
def _free_line(blocked, r, c, dr, dc, steps):
    """True when `steps` moves of (dr, dc) from (r, c) stay on free cells without cutting a corner."""
    for _ in range(steps):
        if blocked[r + dr, c + dc] or (dr != 0 and dc != 0 and (blocked[r + dr, c] or blocked[r, c + dc])):
            return False
        r, c = r + dr, c + dc
    return True


@njit(cache=True)
def _staircase(blocked, r0, c0, r1, c1):
    """A free octile-length route as start -> corner -> goal (diagonal part first, or straight
    part first): the corner cell, or -1 when both staircases are blocked."""
    dr, dc = r1 - r0, c1 - c0
    sr, sc = np.sign(dr), np.sign(dc)
    k = min(abs(dr), abs(dc))
    tr, tc = (0, sc) if abs(dc) > abs(dr) else (sr, 0)  # the straight part's direction
    rest = max(abs(dr), abs(dc)) - k
    cols = blocked.shape[1]
    kr, kc = r0 + k * sr, c0 + k * sc  # diagonal first
    if _free_line(blocked, r0, c0, sr, sc, k) and _free_line(blocked, kr, kc, tr, tc, rest):
        return kr * cols + kc
    kr, kc = r0 + rest * tr, c0 + rest * tc  # straight first
    if _free_line(blocked, r0, c0, tr, tc, rest) and _free_line(blocked, kr, kc, sr, sc, k):
        return kr * cols + kc
    return -1


@njit(cache=True)
def _search(blocked, runs, r0, c0, r1, c1, g, stamp, parent, gen):
    """Route cost start -> goal in SIDE units, or -1 when there is none (or an end is blocked).
    `parent` links each jump point to the one before it. A cell's `stamp` is 2 gen once this
    search has reached it (its g and parent are then this search's) and 2 gen + 1 once expanded."""
    rows, cols = blocked.shape
    if blocked[r0, c0] or blocked[r1, c1]:
        return -1
    goal, start = r1 * cols + c1, r0 * cols + c0
    opened, expanded = 2 * gen, 2 * gen + 1
    stamp[start], g[start], parent[start] = opened, 0, -1
    if start == goal:
        return 0
    corner = _staircase(blocked, r0, c0, r1, c1)
    if corner >= 0:  # nothing in the way: the octile bound is met (most legs, and the cheap case)
        if corner == start or corner == goal:
            parent[goal] = start
        else:
            parent[corner], parent[goal] = start, corner
        return octile(r0, c0, r1, c1)
    keys, cells = np.empty(256, np.int64), np.empty(256, np.int64)
    keys, cells, n = _push(keys, cells, 0, octile(r0, c0, r1, c1) << _G_BITS | ((1 << _G_BITS) - 1), start)
    dirs = np.empty((8, 2), np.int64)
    while n > 0:
        cell, n = _pop(keys, cells, n)
        if stamp[cell] == expanded:
            continue  # a stale heap entry: expanded before with a smaller g
        stamp[cell] = expanded
        if cell == goal:
            return g[cell]
        r, c = cell // cols, cell % cols
        # successor directions, pruned by the direction this jump point was reached from
        m = 0
        if parent[cell] < 0:
            dirs[:] = _DIRS
            m = 8
        else:
            pr, pc = parent[cell] // cols, parent[cell] % cols
            pdr, pdc = np.sign(r - pr), np.sign(c - pc)
            if pdr != 0 and pdc != 0:  # reached diagonally: straight on and its two components
                dirs[0, 0], dirs[0, 1] = pdr, 0
                dirs[1, 0], dirs[1, 1] = 0, pdc
                dirs[2, 0], dirs[2, 1] = pdr, pdc
                m = 3
            elif pdr == 0:  # along a row: straight on, and round any obstacle ending just behind
                dirs[0, 0], dirs[0, 1] = 0, pdc
                m = 1
                for s in (-1, 1):
                    if 0 <= r + s < rows and blocked[r + s, c - pdc] and not blocked[r + s, c]:
                        dirs[m, 0], dirs[m, 1] = s, 0
                        dirs[m + 1, 0], dirs[m + 1, 1] = s, pdc
                        m += 2
            else:  # along a column
                dirs[0, 0], dirs[0, 1] = pdr, 0
                m = 1
                for s in (-1, 1):
                    if 0 <= c + s < cols and blocked[r - pdr, c + s] and not blocked[r, c + s]:
                        dirs[m, 0], dirs[m, 1] = 0, s
                        dirs[m + 1, 0], dirs[m + 1, 1] = pdr, s
                        m += 2
        for d in range(m):
            jr, jc = _jump(blocked, runs, r, c, dirs[d, 0], dirs[d, 1], r1, c1)
            if jr < 0:
                continue
            nxt = jr * cols + jc
            if stamp[nxt] == expanded:
                continue
            ng = g[cell] + octile(r, c, jr, jc)
            if stamp[nxt] == opened and g[nxt] <= ng:
                continue
            stamp[nxt], g[nxt], parent[nxt] = opened, ng, cell
            f = ng + octile(jr, jc, r1, c1)
            keys, cells, n = _push(keys, cells, n, f << _G_BITS | ((1 << _G_BITS) - 1 - ng), nxt)
    return -1


@njit(cache=True)
def _cells(goal, cols, parent):
    """The route's cells, start to goal, filling in the straight runs between jump points."""
    points = [goal]
    while parent[points[-1]] >= 0:
        points.append(parent[points[-1]])
    total = 1
    for k in range(len(points) - 1):
        a, b = points[k], points[k + 1]
        total += max(abs(a // cols - b // cols), abs(a % cols - b % cols))
    out = np.empty((total, 2), np.int64)
    out[0, 0], out[0, 1] = points[-1] // cols, points[-1] % cols
    i = 1
    for k in range(len(points) - 1, 0, -1):
        r, c = points[k] // cols, points[k] % cols
        br, bc = points[k - 1] // cols, points[k - 1] % cols
        dr, dc = np.sign(br - r), np.sign(bc - c)
        while r != br or c != bc:
            r, c = r + dr, c + dc
            out[i, 0], out[i, 1] = r, c
            i += 1
    return out


class GridAStar:
    """Shortest 8-connected routes on one grid (nonzero = blocked), cells as (row, col).

    Loading a grid costs one read of it, a word at a time; each query touches only the cells it
    expands (per-cell generation stamps stand in for clearing the grid between queries, and the
    buffers are kept when a grid of the same shape is loaded, as each new episode does)."""

    def __init__(self, blocked: np.ndarray):
        self.load(blocked)

    def load(self, blocked: np.ndarray) -> None:
        blocked = np.asarray(blocked)
        if blocked.dtype.itemsize != 1:  # the raster is uint8 already; anything wider: nonzero = blocked
            blocked = blocked != 0
        self.blocked = np.ascontiguousarray(blocked).view(np.uint8)
        flat = self.blocked.reshape(-1)
        whole = flat.size - flat.size % 8
        cells = _blocked_cells(flat, flat[:whole].view(np.uint64))
        self.runs = _runs(cells, *self.blocked.shape)
        size = self.blocked.size
        if getattr(self, "g", np.empty(0)).size != size:
            # written through once here (3 ms for the small grid, 185 ms for the 75 MB of the large
            # one; bench/bench_grid.py), else the first searches fault the pages in piecemeal
            self.g = np.zeros(size, np.int32)
            self.parent = np.zeros(size, np.int32)
            self.stamp = np.zeros(size, np.int32)  # 2 gen: reached in search `gen`; 2 gen + 1: expanded
            for buffer in (self.g, self.parent, self.stamp):
                buffer.fill(0)
            self.gen = 0

    def _check(self, **ends) -> None:
        """The compiled search does no bounds checks: a cell off the grid must stop here."""
        rows, cols = self.blocked.shape
        for name, (r, c) in ends.items():
            if not (0 <= r < rows and 0 <= c < cols):
                raise ValueError(f"{name} cell {(r, c)} is off the {rows} x {cols} grid")

    def cost(self, start: tuple[int, int], goal: tuple[int, int]) -> int:
        """Route cost in SIDE units (one straight step = SIDE), or -1 when there is no route."""
        self._check(start=start, goal=goal)
        self.gen += 1
        return int(_search(self.blocked, self.runs, start[0], start[1], goal[0], goal[1], self.g, self.stamp,
                           self.parent, self.gen))

    def path(self, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
        """The route's cells (n x 2, row/col) from start to goal; empty when there is none."""
        if self.cost(start, goal) < 0:
            return np.empty((0, 2), np.int64)
        return _cells(goal[0] * self.blocked.shape[1] + goal[1], self.blocked.shape[1], self.parent)
