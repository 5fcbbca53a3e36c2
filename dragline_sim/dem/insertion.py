"""Initial particle positions: random sequential insertion and regular lattices.

:func:`insert_random` places non-overlapping spheres at uniformly random positions inside an
axis-aligned box (random sequential addition). Spheres are tried largest first; each keeps its
whole volume inside the box. Overlap checks use a hashed uniform grid (cell edge = largest
diameter, linked lists per bucket), so the cost is O(N) in the number of spheres. The compiled
kernel is pure: it consumes a buffer of pre-drawn uniform numbers, so results depend only on the
``numpy.random.Generator`` passed in.

Random insertion jams: without moving spheres it cannot exceed a solid fraction of about 0.38
(the RSA jamming limit for equal spheres), and with a bounded number of attempts it stalls near
0.3. Denser beds come from inserting into a taller box and letting the spheres settle
(deposition) in the DEM engine.

:func:`lattice_positions` gives simple cubic or hexagonal close-packed sphere centres, a
deterministic start that is handy in tests.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dragline_sim.errors import ConfigError

__all__ = ["RSA_JAMMING_FRACTION", "insert_random", "lattice_positions"]

#: Practical solid fraction at which random sequential insertion of spheres stalls.
RSA_JAMMING_FRACTION = 0.3

_STATUS_DONE = 0
_STATUS_NEED_UNIFORMS = 1
_STATUS_JAMMED = 2
_EMPTY = -1


@njit(cache=True)
def _bucket(ci: int, cj: int, ck: int, mask: int) -> int:
    """Hash bucket of integer cell (ci, cj, ck); ``mask`` = table size - 1 (a power of two)."""
    h = (ci * 73856093) ^ (cj * 19349663) ^ (ck * 83492791)
    return h & mask


@njit(cache=True)
def _insert_kernel(
    radius: np.ndarray,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    cell_m: float,
    uniforms: np.ndarray,
    position: np.ndarray,
    head: np.ndarray,
    next_in_bucket: np.ndarray,
    first_particle: int,
    attempts_done: int,
    max_attempts: int,
) -> tuple[int, int, int]:
    """Place spheres ``first_particle..N-1`` in order, consuming rows of ``uniforms``.

    Args:
        radius: (N,) sphere radii, m, in placement order.
        box_lo, box_hi: (3,) box corners, m.
        cell_m: grid cell edge, m; at least the largest diameter.
        uniforms: (M, 3) numbers in [0, 1), one row per attempt.
        position: (N, 3) output centres, m; rows below ``first_particle`` already placed.
        head: (B,) int64 first particle of each hash bucket or -1; B a power of two.
        next_in_bucket: (N,) int64 next particle in the same bucket or -1.
        first_particle: index of the next sphere to place.
        attempts_done: attempts already spent on that sphere in an earlier call.
        max_attempts: attempts allowed per sphere before reporting a jam.

    Returns:
        (next particle to place, attempts spent on it, status): status 0 when all are placed,
        1 when ``uniforms`` ran out (call again with fresh numbers), 2 when a sphere found no
        free spot in ``max_attempts`` tries.
    """
    n = radius.shape[0]
    mask = head.shape[0] - 1
    row = 0
    i = first_particle
    attempts = attempts_done
    while i < n:
        r = radius[i]
        placed = False
        while attempts < max_attempts:
            if row >= uniforms.shape[0]:
                return i, attempts, _STATUS_NEED_UNIFORMS
            x = box_lo[0] + r + uniforms[row, 0] * (box_hi[0] - box_lo[0] - 2.0 * r)
            y = box_lo[1] + r + uniforms[row, 1] * (box_hi[1] - box_lo[1] - 2.0 * r)
            z = box_lo[2] + r + uniforms[row, 2] * (box_hi[2] - box_lo[2] - 2.0 * r)
            row += 1
            attempts += 1
            ci = int(math.floor((x - box_lo[0]) / cell_m))
            cj = int(math.floor((y - box_lo[1]) / cell_m))
            ck = int(math.floor((z - box_lo[2]) / cell_m))
            free = True
            for di in range(-1, 2):
                for dj in range(-1, 2):
                    for dk in range(-1, 2):
                        j = head[_bucket(ci + di, cj + dj, ck + dk, mask)]
                        while j != _EMPTY:
                            dx = position[j, 0] - x
                            dy = position[j, 1] - y
                            dz = position[j, 2] - z
                            reach = radius[j] + r
                            if dx * dx + dy * dy + dz * dz < reach * reach:
                                free = False
                                break
                            j = next_in_bucket[j]
                        if not free:
                            break
                    if not free:
                        break
                if not free:
                    break
            if free:
                position[i, 0] = x
                position[i, 1] = y
                position[i, 2] = z
                b = _bucket(ci, cj, ck, mask)
                next_in_bucket[i] = head[b]
                head[b] = i
                placed = True
                break
        if not placed:
            return i, attempts, _STATUS_JAMMED
        i += 1
        attempts = 0
    return i, 0, _STATUS_DONE


def _check_box(box_lo: np.ndarray, box_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(box_lo, dtype=np.float64)
    hi = np.asarray(box_hi, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,):
        raise ConfigError(f"box_lo and box_hi must have shape (3,), got {lo.shape}, {hi.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ConfigError(f"box needs finite corners with box_hi > box_lo, got {lo}, {hi}")
    return lo, hi


def insert_random(
    radii: np.ndarray,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    rng: np.random.Generator,
    max_attempts_per_particle: int = 2000,
) -> np.ndarray:
    """Random non-overlapping sphere centres inside an axis-aligned box.

    Args:
        radii: (N,) sphere radii, m, all > 0.
        box_lo, box_hi: (3,) opposite box corners, m.
        rng: source of randomness; equal seeds give equal positions.
        max_attempts_per_particle: random tries for one sphere before giving up.

    Returns:
        (N, 3) float64 centres, m, in the order of ``radii``; every sphere lies wholly inside
        the box and no two overlap (centre distance >= sum of radii).

    Raises:
        ConfigError: bad arguments, a sphere wider than the box, or a jam (the message gives the
            number placed and the solid fraction requested).
    """
    radius = np.ascontiguousarray(radii, dtype=np.float64)
    lo, hi = _check_box(box_lo, box_hi)
    if radius.ndim != 1:
        raise ConfigError(f"radii must have shape (N,), got {radius.shape}")
    if max_attempts_per_particle < 1:
        raise ConfigError(
            f"max_attempts_per_particle must be >= 1, got {max_attempts_per_particle}"
        )
    n = radius.shape[0]
    if n == 0:
        return np.zeros((0, 3))
    bad = np.flatnonzero(~(np.isfinite(radius) & (radius > 0.0)))
    if bad.size:
        raise ConfigError(f"radius {bad[0]} is {radius[bad[0]]!r}; radii must be positive")
    extent = hi - lo
    r_max = float(radius.max())
    if 2.0 * r_max > extent.min():
        raise ConfigError(
            f"the largest sphere (diameter {2 * r_max:.4g} m) does not fit in the box "
            f"(extent {extent.tolist()} m); enlarge the box or cap the size distribution"
        )

    order = np.argsort(-radius, kind="stable")
    radius_sorted = np.ascontiguousarray(radius[order])
    position = np.zeros((n, 3))
    buckets = 1 << max(6, int(math.ceil(math.log2(2 * n))))
    head = np.full(buckets, _EMPTY, dtype=np.int64)
    next_in_bucket = np.full(n, _EMPTY, dtype=np.int64)
    batch = max(1024, min(4 * n, 1 << 20))
    placed, attempts, status = 0, 0, _STATUS_NEED_UNIFORMS
    while status == _STATUS_NEED_UNIFORMS:
        uniforms = rng.random((batch, 3))
        placed, attempts, status = _insert_kernel(
            radius_sorted,
            lo,
            hi,
            2.0 * r_max,
            uniforms,
            position,
            head,
            next_in_bucket,
            placed,
            attempts,
            int(max_attempts_per_particle),
        )
    if status == _STATUS_JAMMED:
        box_volume = float(np.prod(extent))
        requested = float(np.sum(4.0 / 3.0 * math.pi * radius**3)) / box_volume
        reached = float(np.sum(4.0 / 3.0 * math.pi * radius_sorted[:placed] ** 3)) / box_volume
        factor = max(1.0, requested / (0.8 * RSA_JAMMING_FRACTION))
        raise ConfigError(
            f"random insertion jammed: placed {placed} of {n} spheres (solid fraction "
            f"{reached:.3f}; requested {requested:.3f}) with {max_attempts_per_particle} "
            f"attempts per sphere. Random sequential insertion stalls near a solid fraction of "
            f"about {RSA_JAMMING_FRACTION}: use a box about {factor:.1f} times taller and let the "
            "spheres settle under gravity (deposition), or insert fewer spheres per batch"
        )
    out = np.empty_like(position)
    out[order] = position
    return out


def lattice_positions(
    radius_m: float,
    box_lo: np.ndarray,
    box_hi: np.ndarray,
    lattice: str = "cubic",
    gap_m: float = 0.0,
    count: int | None = None,
) -> np.ndarray:
    """Sphere centres on a regular lattice filling an axis-aligned box, lowest layers first.

    Args:
        radius_m: sphere radius, m.
        box_lo, box_hi: (3,) opposite box corners, m; spheres stay wholly inside.
        lattice: ``"cubic"`` (simple cubic, solid fraction pi/6 = 0.524 at ``gap_m = 0``) or
            ``"hcp"`` (hexagonal close packed, ABAB layers along z, 0.740 at ``gap_m = 0``).
        gap_m: extra clearance between neighbouring sphere surfaces, m (>= 0).
        count: keep only the first ``count`` centres (sorted by z, then y, then x).

    Returns:
        (M, 3) float64 centres, m; ``M = count`` when given.

    Raises:
        ConfigError: bad arguments, or fewer than ``count`` sites fit in the box.
    """
    lo, hi = _check_box(box_lo, box_hi)
    r = float(radius_m)
    if not (math.isfinite(r) and r > 0.0) or not (math.isfinite(gap_m) and gap_m >= 0.0):
        raise ConfigError(f"need radius_m > 0 and gap_m >= 0, got {radius_m!r}, {gap_m!r}")
    a = 2.0 * r + gap_m
    inner_lo, inner_hi = lo + r, hi - r
    if np.any(inner_hi < inner_lo):
        return _take(np.zeros((0, 3)), count)
    if lattice == "cubic":
        axes = [np.arange(inner_lo[k], inner_hi[k] + 1e-12 * a, a) for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    elif lattice == "hcp":
        dy, dz = a * math.sqrt(3.0) / 2.0, a * math.sqrt(2.0 / 3.0)
        span = inner_hi - inner_lo
        i, j, k = np.meshgrid(
            np.arange(int(span[0] / a) + 2),
            np.arange(int(span[1] / dy) + 2),
            np.arange(int(span[2] / dz) + 2),
            indexing="ij",
        )
        odd_layer = k % 2
        x = inner_lo[0] + a * (i + 0.5 * (j % 2) + 0.5 * odd_layer)
        y = inner_lo[1] + dy * j + odd_layer * a * math.sqrt(3.0) / 6.0
        z = inner_lo[2] + dz * k
        grid = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=-1)
    else:
        raise ConfigError(f"unknown lattice {lattice!r}; valid lattices: cubic, hcp")
    tol = 1e-9 * a
    inside = np.all((grid >= inner_lo - tol) & (grid <= inner_hi + tol), axis=1)
    grid = np.clip(grid[inside], inner_lo, inner_hi)
    grid = grid[np.lexsort((grid[:, 0], grid[:, 1], grid[:, 2]))]
    return _take(grid, count)


def _take(grid: np.ndarray, count: int | None) -> np.ndarray:
    if count is None:
        return grid
    if count < 0 or count > len(grid):
        raise ConfigError(
            f"asked for {count} lattice sites but only {len(grid)} fit in the box; "
            "enlarge the box or reduce the radius or gap"
        )
    return np.ascontiguousarray(grid[:count])
