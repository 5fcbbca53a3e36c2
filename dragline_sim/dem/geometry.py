"""Pure geometric kernels: closest point on a triangle, with the feature it lies on.

The lowest layer of the engine; imports nothing from it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Feature codes returned by closest_point_on_triangle.
FEATURE_FACE = 0
FEATURE_EDGE_AB = 1
FEATURE_EDGE_BC = 2
FEATURE_EDGE_CA = 3
FEATURE_VERTEX_A = 4
FEATURE_VERTEX_B = 5
FEATURE_VERTEX_C = 6


@njit(cache=True, inline="always")
def closest_point_on_triangle(
    px: float, py: float, pz: float, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple:
    """Closest point of triangle (a, b, c) to p, by Voronoi regions (Ericson 2005, 5.1.5).

    a, b, c: vertex coordinates, shape (3,) (m). Returns (qx, qy, qz, feature) with feature one of
    the FEATURE_* codes: the face interior, an edge (AB, BC, CA) or a vertex.
    """
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    apx, apy, apz = px - a[0], py - a[1], pz - a[2]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return a[0], a[1], a[2], FEATURE_VERTEX_A
    bpx, bpy, bpz = px - b[0], py - b[1], pz - b[2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return b[0], b[1], b[2], FEATURE_VERTEX_B
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return a[0] + v * abx, a[1] + v * aby, a[2] + v * abz, FEATURE_EDGE_AB
    cpx, cpy, cpz = px - c[0], py - c[1], pz - c[2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return c[0], c[1], c[2], FEATURE_VERTEX_C
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return a[0] + w * acx, a[1] + w * acy, a[2] + w * acz, FEATURE_EDGE_CA
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (
            b[0] + w * (c[0] - b[0]),
            b[1] + w * (c[1] - b[1]),
            b[2] + w * (c[2] - b[2]),
            FEATURE_EDGE_BC,
        )
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return (
        a[0] + abx * v + acx * w,
        a[1] + aby * v + acy * w,
        a[2] + abz * v + acz * w,
        FEATURE_FACE,
    )


def rotation_matrix(rotation_vector: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector (axis * angle, rad), by Rodrigues' formula."""
    theta = float(np.linalg.norm(rotation_vector))
    if theta == 0.0:
        return np.eye(3)
    k = np.asarray(rotation_vector, dtype=float) / theta
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * kx + (1.0 - np.cos(theta)) * (kx @ kx)
