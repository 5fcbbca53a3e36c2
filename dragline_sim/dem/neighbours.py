"""Neighbour search: a cell list builds a half Verlet list (pairs i < j within R_i + R_j + skin).

The list is stored as CSR rows (``row_start`` (N+1,), ``pair_j`` (P,), j sorted within a row) so
that a particle's pairs as first body are contiguous; ``col_start``/``col_pair`` index the pairs
in which it is the second body. Contact history follows its pair across rebuilds
(:func:`carry_history`). Mesh triangles near each particle are listed the same way.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from dragline_sim.dem.history import H_OVERLAP

MAX_CELLS_PER_PARTICLE = 8  # the grid is coarsened rather than exceed this many cells per ball


@njit(cache=True)
def _bin_particles(position: np.ndarray, cell_size: float, max_cells: int):
    """Counting-sort particles into a uniform grid. Returns (lo, size, dims, start, order)."""
    n = position.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = position[:, d].min()
        hi[d] = position[:, d].max()
    size = cell_size
    dims = np.empty(3, dtype=np.int64)
    while True:
        total = 1
        for d in range(3):
            dims[d] = int((hi[d] - lo[d]) / size) + 1
            total *= dims[d]
        if total <= max_cells:
            break
        size *= 1.5
    cell_of = np.empty(n, dtype=np.int64)
    counts = np.zeros(total + 1, dtype=np.int64)
    for i in range(n):
        cx = min(int((position[i, 0] - lo[0]) / size), dims[0] - 1)
        cy = min(int((position[i, 1] - lo[1]) / size), dims[1] - 1)
        cz = min(int((position[i, 2] - lo[2]) / size), dims[2] - 1)
        c = (cz * dims[1] + cy) * dims[0] + cx
        cell_of[i] = c
        counts[c + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return lo, size, dims, start, order


@njit(cache=True, parallel=True)
def _scan_pairs(
    position, radius, skin, lo, size, dims, start, order, row_start, pair_j, count_only
):
    n = position.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        xi, yi, zi = position[i, 0], position[i, 1], position[i, 2]
        cx = min(int((xi - lo[0]) / size), dims[0] - 1)
        cy = min(int((yi - lo[1]) / size), dims[1] - 1)
        cz = min(int((zi - lo[2]) / size), dims[2] - 1)
        k = 0 if count_only else row_start[i]
        for oz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
            for oy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for ox in range(max(cx - 1, 0), min(cx + 2, dims[0])):
                    c = (oz * dims[1] + oy) * dims[0] + ox
                    for s in range(start[c], start[c + 1]):
                        j = order[s]
                        if j <= i:
                            continue
                        cut = radius[i] + radius[j] + skin
                        dx = position[j, 0] - xi
                        dy = position[j, 1] - yi
                        dz = position[j, 2] - zi
                        if dx * dx + dy * dy + dz * dz < cut * cut:
                            if not count_only:
                                pair_j[k] = j
                            k += 1
        if count_only:
            counts[i] = k
        else:
            # insertion sort of the row, so that history lookups can bisect
            begin = row_start[i]
            for a in range(begin + 1, k):
                value = pair_j[a]
                b = a - 1
                while b >= begin and pair_j[b] > value:
                    pair_j[b + 1] = pair_j[b]
                    b -= 1
                pair_j[b + 1] = value
    return counts


@njit(cache=True)
def _transpose(n, row_start, pair_j):
    counts = np.zeros(n + 1, dtype=np.int64)
    for p in range(pair_j.shape[0]):
        counts[pair_j[p] + 1] += 1
    col_start = np.cumsum(counts)
    fill = col_start[:-1].copy()
    col_pair = np.empty(pair_j.shape[0], dtype=np.int64)
    for i in range(n):
        for p in range(row_start[i], row_start[i + 1]):
            j = pair_j[p]
            col_pair[fill[j]] = p
            fill[j] += 1
    return col_start, col_pair


@njit(cache=True, parallel=True)
def _scan_pairs_strided(position, radius, skin, lo, size, dims, start, order, stride, rows):
    """One pass of :func:`_scan_pairs` that writes particle i's partners into ``rows[i]``
    (N, stride) (int32), sorted; returns the counts (N,), which may exceed ``stride`` (then the row
    was cut short and the caller scans again with two passes)."""
    n = position.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        xi, yi, zi = position[i, 0], position[i, 1], position[i, 2]
        cx = min(int((xi - lo[0]) / size), dims[0] - 1)
        cy = min(int((yi - lo[1]) / size), dims[1] - 1)
        cz = min(int((zi - lo[2]) / size), dims[2] - 1)
        k = 0
        for oz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
            for oy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for ox in range(max(cx - 1, 0), min(cx + 2, dims[0])):
                    c = (oz * dims[1] + oy) * dims[0] + ox
                    for s in range(start[c], start[c + 1]):
                        j = order[s]
                        if j <= i:
                            continue
                        cut = radius[i] + radius[j] + skin
                        dx = position[j, 0] - xi
                        dy = position[j, 1] - yi
                        dz = position[j, 2] - zi
                        if dx * dx + dy * dy + dz * dz < cut * cut:
                            if k < stride:
                                rows[i, k] = j
                            k += 1
        counts[i] = k
        if k <= stride:
            for a in range(1, k):  # insertion sort of the row, so that lookups can bisect
                value = rows[i, a]
                b = a - 1
                while b >= 0 and rows[i, b] > value:
                    rows[i, b + 1] = rows[i, b]
                    b -= 1
                rows[i, b + 1] = value
    return counts


@njit(cache=True, parallel=True)
def _compact_rows(rows, counts, row_start, pair_j):
    for i in prange(rows.shape[0]):
        begin = row_start[i]
        for k in range(counts[i]):
            pair_j[begin + k] = rows[i, k]


def build_pair_list(position: np.ndarray, radius: np.ndarray, skin: float, row_guess: int = 0):
    """Half neighbour list of all pairs closer than R_i + R_j + skin (m).

    ``row_guess``: the most partners a particle is expected to have (say, the longest row of
    the last build): the scan then runs once into rows of that width, and twice (count, then
    fill) only if a row is longer or no guess is given. The list is the same either way.

    Returns (row_start (N+1,), pair_j (P,), col_start (N+1,), col_pair (P,)), all int64.
    """
    n = position.shape[0]
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return np.zeros(1, dtype=np.int64), empty, np.zeros(1, dtype=np.int64), empty
    cell_size = 2.0 * float(radius.max()) + skin
    lo, size, dims, start, order = _bin_particles(
        position, cell_size, max(MAX_CELLS_PER_PARTICLE * n, 27)
    )
    row_start = np.zeros(n + 1, dtype=np.int64)
    if row_guess > 0:
        rows = np.empty((n, int(row_guess)), dtype=np.int32)  # N < 2^31; half the memory
        counts = _scan_pairs_strided(
            position, radius, skin, lo, size, dims, start, order, int(row_guess), rows
        )
        if counts.max() <= row_guess:
            np.cumsum(counts, out=row_start[1:])
            pair_j = np.empty(row_start[-1], dtype=np.int64)
            _compact_rows(rows, counts, row_start, pair_j)
            col_start, col_pair = _transpose(n, row_start, pair_j)
            return row_start, pair_j, col_start, col_pair
    dummy = np.zeros(0, dtype=np.int64)
    counts = _scan_pairs(position, radius, skin, lo, size, dims, start, order, dummy, dummy, True)
    np.cumsum(counts, out=row_start[1:])
    pair_j = np.empty(row_start[-1], dtype=np.int64)
    _scan_pairs(position, radius, skin, lo, size, dims, start, order, row_start, pair_j, False)
    col_start, col_pair = _transpose(n, row_start, pair_j)
    return row_start, pair_j, col_start, col_pair


@njit(cache=True, parallel=True)
def carry_rows(old_row_start, old_pair_j, old_rows, new_row_start, new_pair_j, fresh_column):
    """Per-pair rows for a new pair list: a pair present before keeps its row, others start at
    zero, with column ``fresh_column`` set to NaN (-1: none) to mark them as new.

    Shapes: *_row_start (N+1,), *_pair_j (P,), old_rows (P_old, W). Returns (P_new, W).
    """
    n = new_row_start.shape[0] - 1
    width = old_rows.shape[1]
    rows = np.zeros((new_pair_j.shape[0], width))
    for i in prange(n):
        lo0 = old_row_start[i]
        hi0 = old_row_start[i + 1]
        for p in range(new_row_start[i], new_row_start[i + 1]):
            j = new_pair_j[p]
            a, b = lo0, hi0
            while a < b:  # bisect the sorted old row for j
                m = (a + b) // 2
                if old_pair_j[m] < j:
                    a = m + 1
                else:
                    b = m
            if a < hi0 and old_pair_j[a] == j:
                for f in range(width):
                    rows[p, f] = old_rows[a, f]
            elif fresh_column >= 0:
                rows[p, fresh_column] = math.nan
    return rows


def carry_history(old_row_start, old_pair_j, old_history, new_row_start, new_pair_j):
    """Contact history (P, N_HISTORY) for a new pair list; new pairs get a NaN overlap
    ("no previous step")."""
    return carry_rows(old_row_start, old_pair_j, old_history, new_row_start, new_pair_j, H_OVERLAP)


@njit(cache=True, parallel=True)
def _scan_triangles(position, radius, reach, tri_lo, tri_hi, cand_start, cand_tri, count_only):
    n = position.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    n_tri = tri_lo.shape[0]
    for i in prange(n):
        k = 0 if count_only else cand_start[i]
        r = radius[i] + reach
        for t in range(n_tri):
            inside = True
            for d in range(3):
                x = position[i, d]
                if x < tri_lo[t, d] - r or x > tri_hi[t, d] + r:
                    inside = False
                    break
            if inside:
                if not count_only:
                    cand_tri[k] = t
                k += 1
        counts[i] = k
    return counts


def build_triangle_candidates(
    position: np.ndarray, radius: np.ndarray, triangles: np.ndarray, reach: float
):
    """Triangles whose bounding box, grown by R_i + reach (m), holds particle i's centre.

    triangles: (T, 3, 3) world vertex coordinates. Returns (cand_start (N+1,), cand_tri (K,)).
    """
    n = position.shape[0]
    if triangles.shape[0] == 0 or n == 0:
        return np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    tri_lo = np.ascontiguousarray(triangles.min(axis=1))
    tri_hi = np.ascontiguousarray(triangles.max(axis=1))
    dummy = np.zeros(0, dtype=np.int64)
    counts = _scan_triangles(position, radius, reach, tri_lo, tri_hi, dummy, dummy, True)
    cand_start = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=cand_start[1:])
    cand_tri = np.empty(cand_start[-1], dtype=np.int64)
    _scan_triangles(position, radius, reach, tri_lo, tri_hi, cand_start, cand_tri, False)
    return cand_start, cand_tri


@njit(cache=True, parallel=True)
def near_planes(position, radius, reach, plane_point, plane_normal, has_candidates):
    """(N,) bool: ball i is within R_i + reach (m) of a plane, or has mesh candidates."""
    n = position.shape[0]
    near = np.zeros(n, dtype=np.bool_)
    for i in prange(n):
        hit = has_candidates[i]
        for w in range(plane_point.shape[0]):
            if hit:
                break
            dist = (
                (position[i, 0] - plane_point[w, 0]) * plane_normal[w, 0]
                + (position[i, 1] - plane_point[w, 1]) * plane_normal[w, 1]
                + (position[i, 2] - plane_point[w, 2]) * plane_normal[w, 2]
            )
            hit = dist < radius[i] + reach
        near[i] = hit
    return near


def spatial_order(position: np.ndarray, cell_size: float) -> np.ndarray:
    """(N,) int64: the particles in grid-cell order (cells of about ``cell_size`` m, x fastest,
    then y, then z; by index within a cell). Rows stored in this order put neighbours near each
    other in memory, which is what the force loops read (LIGGGHTS sorts its atoms likewise,
    ``atom_modify sort``)."""
    if position.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    n = position.shape[0]
    return _bin_particles(position, cell_size, max(MAX_CELLS_PER_PARTICLE * n, 27))[4]


@njit(cache=True)
def relabel_pairs(row_start, pair_j, tables, swap_signs, new_of_old):
    """The half pair list in new particle labels (``new_of_old[old] = new``), each pair again
    stored in the row of its smaller label with j sorted, and its per-pair rows moved with it.

    tables: tuple of per-pair tables (P, W_k); swap_signs: matching tuple of (W_k,) signs that a
    row is multiplied by when its pair turns round (the smaller label was the second body).
    Returns (row_start, pair_j, tables) in the new labels.
    """
    n = row_start.shape[0] - 1
    n_pairs = pair_j.shape[0]
    first = np.empty(n_pairs, dtype=np.int64)
    second = np.empty(n_pairs, dtype=np.int64)
    turned = np.zeros(n_pairs, dtype=np.bool_)
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        for p in range(row_start[i], row_start[i + 1]):
            a = new_of_old[i]
            b = new_of_old[pair_j[p]]
            if a > b:
                a, b = b, a
                turned[p] = True
            first[p] = a
            second[p] = b
            counts[a + 1] += 1
    new_row_start = np.cumsum(counts)
    fill = new_row_start[:-1].copy()
    where = np.empty(n_pairs, dtype=np.int64)  # new slot of old pair p
    new_pair_j = np.empty(n_pairs, dtype=np.int64)
    for p in range(n_pairs):
        where[p] = fill[first[p]]
        new_pair_j[where[p]] = second[p]
        fill[first[p]] += 1
    # sort each row by j (rows are short: insertion sort), carrying the slot map
    slot_of = np.empty(n_pairs, dtype=np.int64)  # old pair in new slot s
    for p in range(n_pairs):
        slot_of[where[p]] = p
    for a in range(n):
        begin = new_row_start[a]
        for s in range(begin + 1, new_row_start[a + 1]):
            value = new_pair_j[s]
            old = slot_of[s]
            t = s - 1
            while t >= begin and new_pair_j[t] > value:
                new_pair_j[t + 1] = new_pair_j[t]
                slot_of[t + 1] = slot_of[t]
                t -= 1
            new_pair_j[t + 1] = value
            slot_of[t + 1] = old
    moved = []
    for k in range(len(tables)):
        table = tables[k]
        sign = swap_signs[k]
        out = np.empty_like(table)
        for s in range(n_pairs):
            p = slot_of[s]
            for f in range(table.shape[1]):
                out[s, f] = table[p, f] * sign[f] if turned[p] else table[p, f]
        moved.append(out)
    return new_row_start, new_pair_j, moved
