"""Packing measures for a bed of spheres, shared by our engine and peer codes.

Everything here is pure numpy/scipy and works on plain arrays, so the same functions judge a
bed settled by ``dragline_sim`` and one settled by LIGGGHTS (``dragline_sim.peers.liggghts``).

Conventions: ``position`` is ``(N, 3)`` in metres, ``radius`` is ``(N,)`` in metres, regions are
axis-aligned boxes given by their ``lo`` and ``hi`` corners ``(3,)`` in metres.

Packing fraction is computed exactly up to quadrature error (below 1e-10 of a sphere's volume,
tested against cap volumes and direct integration): a sphere wholly inside the region counts
``4/3 pi r^3``, one wholly outside counts 0, and one cut by the region's faces counts
``int A(z) dz``, where ``A(z)`` is the closed-form area of the disk (the sphere's slice at height
``z``) inside the region's rectangle. The integral is split at every height where the slice
starts touching an edge or passes a corner of the rectangle; on each piece a Gauss-Legendre rule,
after a substitution that flattens the integrand at the piece's ends, converges to machine
precision with 24 nodes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

__all__ = [
    "bed_height",
    "contact_pairs",
    "contact_counts",
    "coordination_number",
    "packing_fraction",
    "sphere_box_volume",
]

# Quadrature on [0, 1] after the substitution t = u^2 (3 - 2u), which flattens the integrand at
# both ends of every piece (where the slice starts touching an edge, A(z) ~ (z - z0)^(3/2)).
_U, _W = np.polynomial.legendre.leggauss(24)
_U, _W = 0.5 * (_U + 1.0), 0.5 * _W
_NODES = _U * _U * (3.0 - 2.0 * _U)
_WEIGHTS = _W * 6.0 * _U * (1.0 - _U)


def _as_positions(position: ArrayLike, radius: ArrayLike) -> tuple[NDArray, NDArray]:
    x = np.asarray(position, dtype=float)
    r = np.asarray(radius, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"position must have shape (N, 3), got {x.shape}")
    if r.ndim == 0:
        r = np.full(len(x), float(r))
    if r.shape != (len(x),):
        raise ValueError(f"radius must have shape ({len(x)},), got {r.shape}")
    if np.any(r <= 0.0):
        raise ValueError("every radius must be positive")
    return x, r


def _as_box(lo: ArrayLike, hi: ArrayLike) -> tuple[NDArray, NDArray]:
    lo_, hi_ = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo_.shape != (3,) or hi_.shape != (3,) or np.any(hi_ <= lo_):
        raise ValueError(f"region needs lo < hi with shape (3,), got lo={lo_}, hi={hi_}")
    return lo_, hi_


def _half_disk_integral(x: NDArray, s: NDArray) -> NDArray:
    """Primitive of sqrt(s^2 - x^2) in x, for |x| <= s (0 where s == 0)."""
    safe = np.where(s > 0.0, s, 1.0)
    ratio = np.clip(x / safe, -1.0, 1.0)
    h = np.sqrt(np.maximum(s * s - x * x, 0.0))
    return np.where(s > 0.0, 0.5 * (x * h + s * s * np.arcsin(ratio)), 0.0)


def _disk_quadrant_area(x_max: NDArray, y_max: NDArray, s: NDArray) -> NDArray:
    """Area of {x^2 + y^2 <= s^2, x <= x_max, y <= y_max} (disk centred at the origin)."""
    u = np.clip(x_max, -s, s)
    y_in = np.clip(y_max, -s, s)
    w = np.sqrt(np.maximum(s * s - y_in * y_in, 0.0))  # chord half-width at y = y_max
    a = -w
    b = np.clip(u, -w, w)
    inner = _half_disk_integral(b, s) - _half_disk_integral(a, s)
    length = b - a
    below_full = 2.0 * (_half_disk_integral(u, s) - _half_disk_integral(-s, s))
    return np.where(y_max >= 0.0, below_full - inner + y_max * length, inner + y_max * length)


def _disk_rectangle_area(s: NDArray, x0: NDArray, x1: NDArray, y0: NDArray, y1: NDArray):
    """Area of a disk of radius s at the origin inside [x0, x1] x [y0, y1]."""
    return (
        _disk_quadrant_area(x1, y1, s)
        - _disk_quadrant_area(x0, y1, s)
        - _disk_quadrant_area(x1, y0, s)
        + _disk_quadrant_area(x0, y0, s)
    )


def sphere_box_volume(
    position: ArrayLike, radius: ArrayLike, region_lo: ArrayLike, region_hi: ArrayLike
) -> NDArray:
    """Volume (m^3) of each sphere that lies inside an axis-aligned box.

    Args:
        position: ``(N, 3)`` sphere centres, m.
        radius: ``(N,)`` sphere radii, m (a scalar is broadcast).
        region_lo, region_hi: ``(3,)`` box corners, m.

    Returns:
        ``(N,)`` volume of each sphere inside the box, m^3; exact to about 1e-10 relative.
    """
    x, r = _as_positions(position, radius)
    lo, hi = _as_box(region_lo, region_hi)
    volume = np.zeros(len(x))
    full = np.all((x - r[:, None] >= lo) & (x + r[:, None] <= hi), axis=1)
    volume[full] = 4.0 / 3.0 * np.pi * r[full] ** 3
    touching = np.all((x + r[:, None] > lo) & (x - r[:, None] < hi), axis=1) & ~full
    if not np.any(touching):
        return volume
    c, rr = x[touching], r[touching]
    rel_lo, rel_hi = lo - c, hi - c  # region corners relative to each centre, (M, 3)
    z_lo = np.maximum(rel_lo[:, 2], -rr)
    z_hi = np.minimum(rel_hi[:, 2], rr)
    # Heights where the slice radius equals the distance to an edge or corner of the rectangle.
    ex = np.stack([rel_lo[:, 0], rel_hi[:, 0]], axis=1)
    ey = np.stack([rel_lo[:, 1], rel_hi[:, 1]], axis=1)
    corners = np.hypot(ex[:, :, None], ey[:, None, :]).reshape(len(c), 4)
    dist = np.concatenate([np.abs(ex), np.abs(ey), corners], axis=1)  # (M, 8)
    z_touch = np.sqrt(np.maximum(rr[:, None] ** 2 - dist**2, 0.0))
    breaks = np.concatenate([z_lo[:, None], z_hi[:, None], z_touch, -z_touch], axis=1)
    breaks = np.sort(np.clip(breaks, z_lo[:, None], z_hi[:, None]), axis=1)  # (M, 18)
    a, b = breaks[:, :-1], breaks[:, 1:]  # sub-intervals (M, 17)
    length = b - a
    z = a[..., None] + length[..., None] * _NODES  # (M, 17, G)
    s = np.sqrt(np.maximum(rr[:, None, None] ** 2 - z**2, 0.0))

    def per_node(v: NDArray) -> NDArray:
        return v[:, None, None]

    area = _disk_rectangle_area(
        s,
        per_node(rel_lo[:, 0]),
        per_node(rel_hi[:, 0]),
        per_node(rel_lo[:, 1]),
        per_node(rel_hi[:, 1]),
    )
    volume[touching] = np.sum(length * np.sum(area * _WEIGHTS, axis=-1), axis=1)
    return volume


def packing_fraction(
    position: ArrayLike, radius: ArrayLike, region_lo: ArrayLike, region_hi: ArrayLike
) -> float:
    """Solid volume fraction of spheres in an axis-aligned sampling region.

    Partial spheres cut by the region's faces count only their part inside
    (see :func:`sphere_box_volume`), so the result is exact for any region, e.g. ``pi/6`` for
    a simple cubic lattice sampled over any whole number of unit cells at any offset.

    Args:
        position: ``(N, 3)`` sphere centres, m.
        radius: ``(N,)`` radii, m.
        region_lo, region_hi: ``(3,)`` corners of the sampling region, m. Keep it a few
            diameters away from walls and the free surface to measure the bulk.

    Returns:
        Solid volume inside the region divided by the region's volume (dimensionless).
    """
    lo, hi = _as_box(region_lo, region_hi)
    solid = float(np.sum(sphere_box_volume(position, radius, lo, hi)))
    return solid / float(np.prod(hi - lo))


def bed_height(position: ArrayLike, radius: ArrayLike, quantile: float = 0.99) -> float:
    """Height of the free surface of a bed: a high quantile of the particle tops ``z + r``.

    Args:
        position: ``(N, 3)`` sphere centres, m (gravity along -z).
        radius: ``(N,)`` radii, m.
        quantile: which quantile of ``z_i + r_i`` to report, in (0, 1]; 1.0 gives the highest
            top, the default 0.99 ignores a few particles perched above the surface.

    Returns:
        Surface height, m.
    """
    x, r = _as_positions(position, radius)
    if not 0.0 < quantile <= 1.0:
        raise ValueError(f"quantile must be in (0, 1], got {quantile}")
    return float(np.quantile(x[:, 2] + r, quantile))


def contact_pairs(
    position: ArrayLike, radius: ArrayLike, tolerance: float = 1e-9
) -> NDArray[np.intp]:
    """Pairs of spheres in contact: centre distance < ``(r_i + r_j) * (1 + tolerance)``.

    Args:
        position: ``(N, 3)`` centres, m.
        radius: ``(N,)`` radii, m.
        tolerance: relative slack on the contact distance, so that exactly touching spheres
            (a lattice) count as in contact despite rounding.

    Returns:
        ``(M, 2)`` int array of indices ``i < j``, rows sorted.
    """
    x, r = _as_positions(position, radius)
    if len(x) < 2:
        return np.empty((0, 2), dtype=np.intp)
    tree = cKDTree(x)
    reach = 2.0 * float(r.max()) * (1.0 + tolerance)
    pairs = tree.query_pairs(reach, output_type="ndarray").astype(np.intp)
    if len(pairs) == 0:
        return np.empty((0, 2), dtype=np.intp)
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    keep = d < (r[pairs[:, 0]] + r[pairs[:, 1]]) * (1.0 + tolerance)
    pairs = np.sort(pairs[keep], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def contact_counts(
    position: ArrayLike,
    radius: ArrayLike,
    tolerance: float = 1e-9,
    exclude_rattlers: bool = False,
    min_contacts: int = 4,
) -> NDArray[np.intp]:
    """Number of sphere-sphere contacts of each particle (walls not counted).

    With ``exclude_rattlers`` the particles with fewer than ``min_contacts`` contacts are
    removed repeatedly (their contacts no longer count for their neighbours) until none is
    left; removed particles get ``-1``.

    Returns:
        ``(N,)`` contacts per particle, or -1 for a rattler.
    """
    x, r = _as_positions(position, radius)
    pairs = contact_pairs(x, r, tolerance)
    active = np.ones(len(x), dtype=bool)
    while True:
        live = pairs[active[pairs[:, 0]] & active[pairs[:, 1]]]
        counts = np.bincount(live.ravel(), minlength=len(x))
        if not exclude_rattlers:
            break
        rattlers = active & (counts < min_contacts)
        if not np.any(rattlers):
            break
        active &= ~rattlers
    return np.where(active, counts, -1).astype(np.intp)


def coordination_number(
    position: ArrayLike,
    radius: ArrayLike,
    tolerance: float = 1e-9,
    exclude_rattlers: bool = False,
    region: tuple[ArrayLike, ArrayLike] | None = None,
    min_contacts: int = 4,
) -> float:
    """Mean number of sphere-sphere contacts per particle.

    Args:
        position: ``(N, 3)`` centres, m.
        radius: ``(N,)`` radii, m.
        tolerance: relative slack on the contact distance (see :func:`contact_pairs`).
        exclude_rattlers: drop particles with fewer than ``min_contacts`` contacts,
            repeatedly (see :func:`contact_counts`), before averaging.
        region: optional ``(lo, hi)`` box; only particles whose centre lies inside are averaged
            (their contacts with particles outside still count), to keep wall and free-surface
            particles out of the mean.
        min_contacts: rattler threshold.

    Returns:
        Mean contacts per averaged particle (walls not counted); NaN if none is averaged.
    """
    x, r = _as_positions(position, radius)
    counts = contact_counts(x, r, tolerance, exclude_rattlers, min_contacts)
    chosen = counts >= 0
    if region is not None:
        lo, hi = _as_box(*region)
        chosen &= np.all((x >= lo) & (x <= hi), axis=1)
    if not np.any(chosen):
        return float("nan")
    return float(np.mean(counts[chosen]))
