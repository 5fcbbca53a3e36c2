"""Contact loops: apply a contact law to every ball-ball pair and every ball-facet contact.

The loops hold the geometry (who touches whom, the normal, the lever arms, the relative
velocity at the contact point) and the bookkeeping (where forces, torques and works go); the
physics is the law's (:mod:`dragline_sim.dem.law`). Each loop is built for one law by a
factory (:func:`pair_forces_for`, :func:`facet_forces_for`, :func:`strain_energy_for`) that
closes the loop over the law's compiled functions, which Numba then inlines: one compiled loop
per law configuration, cached like the law, with nothing of the pieces a law leaves out.

Both loops are race-free: the pair loop writes one force slot per pair (gathered per particle
afterwards), the facet loop runs per particle over its own contact slots. Energies are kept per
particle (cumulative slip, dashpot and boundary work) and summed by the engine when asked; the
strain energy stored in the springs follows from the contact histories.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numba
import numpy as np
from numba import njit, prange

from dragline_sim.dem.geometry import FEATURE_EDGE_AB, FEATURE_FACE, closest_point_on_triangle
from dragline_sim.dem.history import H_OVERLAP, N_HISTORY
from dragline_sim.dem.law import ContactLaw, LawSelection
from dragline_sim.dem.pieces import read_parameters

FASTMATH = {"contract", "arcp", "nsz"}  # the pair loop's floating-point options

# Error bits set by the compiled loops and decoded by the engine.
ERROR_FACET_SLOTS = 1  # a particle touched more facets than it has history slots
ERROR_FACET_CANDIDATES = 2  # too many mesh features within reach of one particle

KEY_EMPTY = -1
KEY_KIND_STRIDE = 1 << 40  # mesh feature keys: (kind + 1) * stride + global feature id
MAX_MESH_CANDIDATES = 48
NEAR_MARGIN = 0.1  # a facet within 0.1 R of a ball keeps a slot, so eq. 3.11 sees the gap
SAME_POINT = 1e-6  # closest points closer than this times R are one contact


@functools.cache
def pair_forces_for(law: ContactLaw) -> Callable:
    """The ball-ball loop of ``law``: ``pair_forces(position, velocity, spin, radius, mass,
    inertia, row_start, pair_j, pair_slot, history, rolling, params, dt, pair_force,
    pair_torque_j, force, torque, slip_work, dashpot_work)``, over the half list (pairs i < j
    in row i).

    Sets force/torque (N, 3) of each particle i to the sum over its own row; stores what body j
    of each pair receives in pair_force (P, 3) (the force on i: j gets minus it) and
    pair_torque_j (P, 3) at row ``pair_slot[p]``, the pair's place in j's column list, so that
    :func:`gather_pair_forces` reads each particle's share contiguously. Adds to
    slip_work/dashpot_work (N,) (J). history (P, N_HISTORY) and rolling (P, N_ROLLING; (0,
    N_ROLLING) for a law without rolling resistance) follow the pair list; inertia (N,) kg
    m^2; params (N_PARAMETERS,): the law's :class:`~dragline_sim.dem.pieces.ContactParameters`.

    A law's rolling moment goes to i in torque and minus it to j in pair_torque_j, its works
    to slip_work and dashpot_work after the pair's own; its attraction pulls i towards j
    along the centre line, into force and pair_force. (Rolling and cohesion were once
    separate passes over the pairs; the sums keep those passes' order, so results are the
    same to the bit.)
    """
    touch, moment, release_moment = law.touch, law.moment, law.release_moment
    law_attraction, part, idle = law.attraction, law.part, law.idle
    moments, attraction = law.has_moment, law.has_attraction

    @njit(cache=True, parallel=True, error_model="numpy", fastmath=FASTMATH)
    def pair_forces(position, velocity, spin, radius, mass, inertia, row_start, pair_j,
                    pair_slot, history, rolling, params, dt, pair_force, pair_torque_j, force,
                    torque, slip_work, dashpot_work):  # fmt: skip
        n = position.shape[0]
        p_ball = read_parameters(params)  # named, and in registers through the loop
        for i in prange(n):
            ri = radius[i]
            e_slip = 0.0
            e_dashpot = 0.0
            e_moment_slip = 0.0  # the moments' works, added after the forces' (see above)
            e_moment_dashpot = 0.0
            fix, fiy, fiz = 0.0, 0.0, 0.0
            tix, tiy, tiz = 0.0, 0.0, 0.0
            mix, miy, miz = 0.0, 0.0, 0.0
            cix, ciy, ciz = 0.0, 0.0, 0.0  # attraction, added after the contact forces
            for p in range(row_start[i], row_start[i + 1]):
                j = pair_j[p]
                dx = position[j, 0] - position[i, 0]
                dy = position[j, 1] - position[i, 1]
                dz = position[j, 2] - position[i, 2]
                d2 = dx * dx + dy * dy + dz * dz
                rj = radius[j]
                reach = ri + rj
                if d2 >= reach * reach and not history[p, H_OVERLAP] > 0.0:
                    # apart now and at the last step (or a new pair): the history is already
                    # clear, and so are the j-side buffers (zeroed at allocation or when the
                    # pair parted). Keep the gap for eq. 3.11 without a square root:
                    # (d^2 - S^2) / 2S equals d - S to first order in the gap (relative error
                    # gap / 2S).
                    gap = -(d2 - reach * reach) / (2.0 * reach)
                    released = idle(p_ball, history, rolling, p, gap, ri, rj)
                    if moments:
                        e_moment_slip += released
                    continue
                dist = math.sqrt(d2)
                overlap = reach - dist
                if overlap <= 0.0:
                    slip, moment_slip = part(p_ball, history, rolling, p, overlap, ri, rj)
                    e_slip += slip
                    c = pair_slot[p]
                    for d in range(3):
                        pair_force[c, d] = 0.0
                        pair_torque_j[c, d] = 0.0
                    if moments:
                        e_moment_slip += moment_slip
                    continue
                nx, ny, nz = dx / dist, dy / dist, dz / dist
                li = ri - 0.5 * overlap  # lever arms from each centre to the contact point
                lj = rj - 0.5 * overlap
                # velocity of j relative to i at the contact point
                wi0, wi1, wi2 = spin[i, 0], spin[i, 1], spin[i, 2]
                wj0, wj1, wj2 = spin[j, 0], spin[j, 1], spin[j, 2]
                vx = (
                    velocity[j, 0]
                    - velocity[i, 0]
                    - lj * (wj1 * nz - wj2 * ny)
                    - li * (wi1 * nz - wi2 * ny)
                )
                vy = (
                    velocity[j, 1]
                    - velocity[i, 1]
                    - lj * (wj2 * nx - wj0 * nz)
                    - li * (wi2 * nx - wi0 * nz)
                )
                vz = (
                    velocity[j, 2]
                    - velocity[i, 2]
                    - lj * (wj0 * ny - wj1 * nx)
                    - li * (wi0 * ny - wi1 * nx)
                )
                fx, fy, fz, slip, dashpot, fn_linear, fn_total, kn = touch(
                    overlap, nx, ny, nz, vx, vy, vz, ri, rj, mass[i], mass[j], p_ball,
                    history, p, dt,
                )  # fmt: skip
                c = pair_slot[p]
                pair_force[c, 0] = fx
                pair_force[c, 1] = fy
                pair_force[c, 2] = fz
                # torque = lever * n x f on both bodies (f on i; -f at -lj n on j: lj n x f)
                cx = ny * fz - nz * fy
                cy = nz * fx - nx * fz
                cz = nx * fy - ny * fx
                fix += fx
                fiy += fy
                fiz += fz
                tix += li * cx
                tiy += li * cy
                tiz += li * cz
                pair_torque_j[c, 0] = lj * cx
                pair_torque_j[c, 1] = lj * cy
                pair_torque_j[c, 2] = lj * cz
                e_slip += slip
                e_dashpot += dashpot
                if moments and not fn_linear > 0.0:  # no normal force: nothing to resist
                    e_moment_slip += release_moment(p_ball, kn, ri, rj, rolling, p)
                elif moments:
                    mx, my, mz, moment_slip, moment_dashpot = moment(
                        p_ball, fn_linear, fn_total, kn, nx, ny, nz, wi0 - wj0, wi1 - wj1,
                        wi2 - wj2, ri, rj, mass[i], mass[j], inertia[i], inertia[j], rolling, p,
                        dt,
                    )  # fmt: skip
                    mix += mx
                    miy += my
                    miz += mz
                    pair_torque_j[c, 0] -= mx
                    pair_torque_j[c, 1] -= my
                    pair_torque_j[c, 2] -= mz
                    e_moment_slip += moment_slip
                    e_moment_dashpot += moment_dashpot
                if attraction:
                    scale = law_attraction(p_ball, overlap, ri, rj) / dist
                    pair_force[c, 0] += scale * dx
                    pair_force[c, 1] += scale * dy
                    pair_force[c, 2] += scale * dz
                    cix += scale * dx
                    ciy += scale * dy
                    ciz += scale * dz
            force[i, 0] = fix
            force[i, 1] = fiy
            force[i, 2] = fiz
            torque[i, 0] = tix
            torque[i, 1] = tiy
            torque[i, 2] = tiz
            slip_work[i] += e_slip
            dashpot_work[i] += e_dashpot
            if moments:
                torque[i, 0] += mix
                torque[i, 1] += miy
                torque[i, 2] += miz
                slip_work[i] += e_moment_slip
                dashpot_work[i] += e_moment_dashpot
            if attraction:
                force[i, 0] += cix
                force[i, 1] += ciy
                force[i, 2] += ciz

    return pair_forces


@njit(cache=True, inline="always")
def _tri_vertices(vertices, faces, t):
    return vertices[faces[t, 0]], vertices[faces[t, 1]], vertices[faces[t, 2]]


@njit(cache=True)
def _closest_point_is(px, py, pz, q, vertices, faces, f, tol2) -> bool:
    """Whether face f's closest point to p is q (within sqrt(tol2))."""
    a, b, c = _tri_vertices(vertices, faces, f)
    qx, qy, qz, _ = closest_point_on_triangle(px, py, pz, a, b, c)
    return (qx - q[0]) ** 2 + (qy - q[1]) ** 2 + (qz - q[2]) ** 2 < tol2


@njit(cache=True, error_model="numpy")
def _mesh_contacts(xi, yi, zi, r, margin, n_planes, n_slots, count, overflow, new_key, new_body,
                   new_q, new_n, new_overlap, start, stop, cand_tri, vertices, faces, face_edges,
                   face_mesh, face_normal, edge_faces, vertex_face_start, vertex_faces, c_kind,
                   c_id, c_tri, c_q, c_dist):  # fmt: skip
    """Add the mesh features (faces, then edges and vertices not covered by a touched face) that
    the ball at (xi, yi, zi) of radius r touches or nears (within margin) among its candidate
    triangles cand_tri[start:stop] to its new contacts (new_* rows from ``count``); returns
    (count, overflow) with overflow's bits 1 (slots full) and 2 (candidates full) set as
    :func:`facet_forces_for`'s loop reports them. A function of its own, called only by balls
    with mesh candidates: the facet loop's compiled body is smaller by it (compile time), and
    it compiles once for every law. c_*: scratch rows (MAX_MESH_CANDIDATES,)."""
    m = 0
    for s in range(start, stop):
        t = cand_tri[s]
        a, b, c = _tri_vertices(vertices, faces, t)
        qx, qy, qz, feature = closest_point_on_triangle(xi, yi, zi, a, b, c)
        dist = math.sqrt((qx - xi) ** 2 + (qy - yi) ** 2 + (qz - zi) ** 2)
        if dist >= r + margin:
            continue
        if m == MAX_MESH_CANDIDATES:
            overflow |= 2
            break
        if feature == FEATURE_FACE:
            c_kind[m] = 0
            c_id[m] = t
        elif feature <= FEATURE_EDGE_AB + 2:
            c_kind[m] = 1
            c_id[m] = face_edges[t, feature - FEATURE_EDGE_AB]
        else:
            c_kind[m] = 2
            c_id[m] = faces[t, feature - 4]
        c_tri[m] = t
        c_q[m, 0], c_q[m, 1], c_q[m, 2] = qx, qy, qz
        c_dist[m] = dist
        m += 1
    for kind in range(3):
        for u in range(m):
            if c_kind[u] != kind:
                continue
            t = c_tri[u]
            key = (kind + 1) * KEY_KIND_STRIDE + c_id[u]
            duplicate = False
            tol2 = (SAME_POINT * r) ** 2
            for v in range(count):
                if new_key[v] == key:
                    duplicate = True
                elif new_body[v] == n_planes + face_mesh[t]:
                    gap2 = 0.0
                    for d in range(3):
                        gap2 += (new_q[v, d] - c_q[u, d]) ** 2
                    duplicate = duplicate or gap2 < tol2
            if kind > 0 and not duplicate:
                # an edge or vertex contact is real only where it is the closest point
                # of every face around that edge or vertex (else a face is closer)
                if kind == 1:
                    e = c_id[u]
                    for side in range(2):
                        f = edge_faces[e, side]
                        if f >= 0 and not _closest_point_is(
                            xi, yi, zi, c_q[u], vertices, faces, f, tol2
                        ):
                            duplicate = True
                else:
                    vtx = c_id[u]
                    for s in range(vertex_face_start[vtx], vertex_face_start[vtx + 1]):
                        f = vertex_faces[s]
                        if not _closest_point_is(
                            xi, yi, zi, c_q[u], vertices, faces, f, tol2
                        ):
                            duplicate = True
            if duplicate:
                continue
            if count == n_slots:
                overflow |= 1
                break
            body = n_planes + face_mesh[t]
            new_key[count] = key
            new_body[count] = body
            dist = c_dist[u]
            for d in range(3):
                new_q[count, d] = c_q[u, d]
            if dist > 1e-12 * r:
                new_n[count, 0] = (c_q[u, 0] - xi) / dist
                new_n[count, 1] = (c_q[u, 1] - yi) / dist
                new_n[count, 2] = (c_q[u, 2] - zi) / dist
            else:  # centre on the triangle: push along the face normal
                for d in range(3):
                    new_n[count, d] = -face_normal[t, d]
            new_overlap[count] = r - dist
            count += 1
    return count, overflow


@functools.cache
def facet_forces_for(selection: LawSelection) -> Callable:
    """The ball-facet loop of the boundary bodies' laws (``selection``): ``facet_forces(...)``,
    arguments as below; body ``b``'s contacts follow law ``body_law[b]`` of the selection with
    the parameters ``body_params[b]``."""
    touch, moment, release_moment = selection.touch, selection.moment, selection.release_moment
    law_attraction, part = selection.attraction, selection.part
    moments, attraction = selection.has_moment, selection.has_attraction

    @njit(cache=True, parallel=True, error_model="numpy")
    def facet_forces(
        position,
        velocity,
        spin,
        radius,
        mass,
        dt,
        plane_point,
        plane_normal,
        plane_velocity,
        vertices,
        faces,
        face_edges,
        face_mesh,
        face_normal,
        edge_faces,
        vertex_face_start,
        vertex_faces,
        mesh_velocity,
        mesh_spin,
        mesh_center,
        cand_start,
        cand_tri,
        near_boundary,
        body_params,
        body_law,
        slot_key,
        slot_history,
        slot_rolling,
        slot_normal,
        slot_body,
        slot_force,
        slot_point,
        inertia,
        force,
        torque,
        slip_work,
        dashpot_work,
        boundary_work,
        threads,
        col_start,
        pair_force,
        pair_torque_j,
    ):
        """Ball-plane and ball-triangle contacts, per particle over its history slots.

        Planes are bodies 0..W-1 and meshes W..W+M-1: body_params (B, N_PARAMETERS) (rows
        of :class:`~dragline_sim.dem.pieces.ContactParameters`) and body_law (B,) (int64, an
        index into the selection's laws) give each body's contact law.
        near_boundary (N,) bool, from the last neighbour rebuild, marks the balls that may touch
        a plane or have mesh candidates; the others are skipped.
        Slots (N, S): key (int64; KEY_EMPTY when free), history (N, S, N_HISTORY), rolling
        history (N, S, N_ROLLING) when a body's law has rolling resistance, else (N, S, 0),
        normal (N, S, 3), body (N, S), force on the body (N, S, 3) and contact point (N, S, 3)
        for body resultants. inertia (N,): moments of inertia of the balls (kg m^2).
        Adds the facet forces/torques to force/torque (N, 3), and accumulates slip, dashpot and
        boundary work (N,) (J). ``threads``: an upper bound of Numba
        thread ids (``numba.config.NUMBA_NUM_THREADS``), for per-thread scratch rows. Returns an
        ERROR_* bitmask. In the same pass, it completes the ball-ball forces of
        :func:`pair_forces_for` (col_start, pair_force, pair_torque_j: as in
        :func:`gather_pair_forces`), which saves a sweep over the particles.
        """
        n = position.shape[0]
        n_planes = plane_point.shape[0]
        n_slots = slot_key.shape[1]
        n_rolling = slot_rolling.shape[2]  # 0 when no body has rolling resistance
        slot_overflows = 0
        candidate_overflows = 0
        scratch_key = np.empty((threads, n_slots), dtype=np.int64)
        scratch_body = np.zeros((threads, n_slots), dtype=np.int64)
        scratch_q = np.zeros((threads, n_slots, 3))
        scratch_n = np.zeros((threads, n_slots, 3))
        scratch_overlap = np.zeros((threads, n_slots))
        scratch_old_key = np.empty((threads, n_slots), dtype=np.int64)
        scratch_old_history = np.empty((threads, n_slots, N_HISTORY))
        scratch_old_normal = np.empty((threads, n_slots, 3))
        scratch_used = np.empty((threads, n_slots), dtype=np.bool_)
        scratch_body_old = np.empty((threads, n_slots), dtype=np.int64)
        scratch_history = np.empty((threads, n_slots, N_HISTORY))
        scratch_old_rolling = np.empty((threads, n_slots, n_rolling))
        scratch_rolling = np.empty((threads, n_slots, n_rolling))
        cand_kind = np.empty((threads, MAX_MESH_CANDIDATES), dtype=np.int64)
        cand_id = np.empty((threads, MAX_MESH_CANDIDATES), dtype=np.int64)
        cand_face = np.empty((threads, MAX_MESH_CANDIDATES), dtype=np.int64)
        cand_q = np.empty((threads, MAX_MESH_CANDIDATES, 3))
        cand_dist = np.empty((threads, MAX_MESH_CANDIDATES))
        for i in prange(n):
            r = radius[i]
            xi, yi, zi = position[i, 0], position[i, 1], position[i, 2]
            margin = NEAR_MARGIN * r
            _add_second_body_share(i, col_start, pair_force, pair_torque_j, force, torque)
            if not near_boundary[i]:  # fast path for the bulk: no boundary within reach
                if slot_key[i, 0] != KEY_EMPTY:
                    for k in range(n_slots):
                        slot_key[i, k] = KEY_EMPTY
                        slot_body[i, k] = -1
                        for d in range(3):
                            slot_force[i, k, d] = 0.0
                continue
            # new contacts found this step
            tid = numba.get_thread_id()  # per-thread scratch rows: no allocation per particle
            new_key = scratch_key[tid]
            new_body = scratch_body[tid]
            new_q = scratch_q[tid]
            new_n = scratch_n[tid]
            new_overlap = scratch_overlap[tid]
            count = 0
            overflow = 0
            for w in range(n_planes):
                dist = (
                    (xi - plane_point[w, 0]) * plane_normal[w, 0]
                    + (yi - plane_point[w, 1]) * plane_normal[w, 1]
                    + (zi - plane_point[w, 2]) * plane_normal[w, 2]
                )
                if dist < r + margin:
                    if count == n_slots:
                        overflow |= 1
                        break
                    new_key[count] = w
                    new_body[count] = w
                    for d in range(3):
                        new_n[count, d] = -plane_normal[w, d]
                        new_q[count, d] = position[i, d] - dist * plane_normal[w, d]
                    new_overlap[count] = r - dist
                    count += 1
            # mesh features: faces first, then edges and vertices not covered by a touched face
            if cand_start[i + 1] > cand_start[i]:
                count, overflow = _mesh_contacts(
                    xi, yi, zi, r, margin, n_planes, n_slots, count, overflow, new_key,
                    new_body, new_q, new_n, new_overlap, cand_start[i], cand_start[i + 1],
                    cand_tri, vertices, faces, face_edges, face_mesh, face_normal, edge_faces,
                    vertex_face_start, vertex_faces, cand_kind[tid], cand_id[tid],
                    cand_face[tid], cand_q[tid], cand_dist[tid],
                )  # fmt: skip
            slot_overflows += overflow & 1
            candidate_overflows += overflow >> 1
            # carry history from last step's slots: same key, else the same body's closest normal
            n_old = 0
            while n_old < n_slots and slot_key[i, n_old] != KEY_EMPTY:
                n_old += 1
            old_key = scratch_old_key[tid]
            old_history = scratch_old_history[tid]
            old_normal = scratch_old_normal[tid]
            old_body = scratch_body_old[tid]
            old_used = scratch_used[tid]
            old_rolling = scratch_old_rolling[tid]
            for o in range(n_old):
                old_key[o] = slot_key[i, o]
                old_body[o] = slot_body[i, o]
                old_used[o] = False
                for f in range(N_HISTORY):
                    old_history[o, f] = slot_history[i, o, f]
                for f in range(n_rolling):
                    old_rolling[o, f] = slot_rolling[i, o, f]
                for d in range(3):
                    old_normal[o, d] = slot_normal[i, o, d]
            hist = scratch_history[tid]
            roll = scratch_rolling[tid]
            for k in range(count):
                for f in range(N_HISTORY):
                    hist[k, f] = 0.0
                for f in range(n_rolling):
                    roll[k, f] = 0.0
                hist[k, H_OVERLAP] = math.nan
                match = -1
                for o in range(n_old):
                    if old_key[o] == new_key[k] and not old_used[o]:
                        match = o
                if match < 0:
                    best = 0.95
                    for o in range(n_old):
                        if old_used[o] or old_key[o] < n_planes:
                            continue
                        if old_body[o] != new_body[k]:
                            continue
                        cos = (
                            old_normal[o, 0] * new_n[k, 0]
                            + old_normal[o, 1] * new_n[k, 1]
                            + old_normal[o, 2] * new_n[k, 2]
                        )
                        if cos > best:
                            best = cos
                            match = o
                if match >= 0:
                    old_used[match] = True
                    for f in range(N_HISTORY):
                        hist[k, f] = old_history[match, f]
                    for f in range(n_rolling):
                        roll[k, f] = old_rolling[match, f]
            e_slip = 0.0
            e_dashpot = 0.0
            e_boundary = 0.0
            for k in range(count):
                body = new_body[k]
                nx, ny, nz = new_n[k, 0], new_n[k, 1], new_n[k, 2]
                overlap = new_overlap[k]
                lever = r - 0.5 * overlap
                # boundary velocity at the contact point
                if body < n_planes:
                    bx, by, bz = (
                        plane_velocity[body, 0],
                        plane_velocity[body, 1],
                        plane_velocity[body, 2],
                    )
                else:
                    mesh = body - n_planes
                    rx = new_q[k, 0] - mesh_center[mesh, 0]
                    ry = new_q[k, 1] - mesh_center[mesh, 1]
                    rz = new_q[k, 2] - mesh_center[mesh, 2]
                    w0, w1, w2 = mesh_spin[mesh, 0], mesh_spin[mesh, 1], mesh_spin[mesh, 2]
                    bx = mesh_velocity[mesh, 0] + w1 * rz - w2 * ry
                    by = mesh_velocity[mesh, 1] + w2 * rx - w0 * rz
                    bz = mesh_velocity[mesh, 2] + w0 * ry - w1 * rx
                w0, w1, w2 = spin[i, 0], spin[i, 1], spin[i, 2]
                vx = bx - velocity[i, 0] - lever * (w1 * nz - w2 * ny)
                vy = by - velocity[i, 1] - lever * (w2 * nx - w0 * nz)
                vz = bz - velocity[i, 2] - lever * (w0 * ny - w1 * nx)
                variant = body_law[body]
                p = read_parameters(body_params[body])
                if overlap <= 0.0:  # within the near margin, or just parted: springs released
                    slip, moment_slip = part(variant, p, hist, roll, k, overlap, r, math.inf)
                    e_slip += slip
                    if moments:
                        e_slip += moment_slip
                    for d in range(3):
                        slot_force[i, k, d] = 0.0
                    continue
                fx, fy, fz, slip, dashpot, fn_linear, fn_total, kn = touch(
                    variant, overlap, nx, ny, nz, vx, vy, vz, r, math.inf, mass[i], math.inf, p,
                    hist, k, dt,
                )  # fmt: skip
                force[i, 0] += fx
                force[i, 1] += fy
                force[i, 2] += fz
                torque[i, 0] += lever * (ny * fz - nz * fy)
                torque[i, 1] += lever * (nz * fx - nx * fz)
                torque[i, 2] += lever * (nx * fy - ny * fx)
                e_slip += slip
                e_dashpot += dashpot
                e_boundary += (fx * bx + fy * by + fz * bz) * dt
                if attraction:  # towards the facet; the body takes minus it too (below)
                    pull = law_attraction(variant, p, overlap, r, math.inf)
                    force[i, 0] += pull * nx
                    force[i, 1] += pull * ny
                    force[i, 2] += pull * nz
                    e_boundary += pull * (nx * bx + ny * by + nz * bz) * dt
                    fx += pull * nx
                    fy += pull * ny
                    fz += pull * nz
                if moments and not fn_linear > 0.0:  # no normal force: nothing to resist
                    e_slip += release_moment(variant, p, kn, r, math.inf, roll, k)
                elif moments:
                    sw0, sw1, sw2 = 0.0, 0.0, 0.0  # the body's spin
                    if body >= n_planes:
                        sw0 = mesh_spin[body - n_planes, 0]
                        sw1 = mesh_spin[body - n_planes, 1]
                        sw2 = mesh_spin[body - n_planes, 2]
                    mx, my, mz, moment_slip, moment_dashpot = moment(
                        variant, p, fn_linear, fn_total, kn, nx, ny, nz, w0 - sw0, w1 - sw1,
                        w2 - sw2, r, math.inf, mass[i], math.inf, inertia[i], math.inf, roll, k,
                        dt,
                    )  # fmt: skip
                    torque[i, 0] += mx
                    torque[i, 1] += my
                    torque[i, 2] += mz
                    e_slip += moment_slip
                    e_dashpot += moment_dashpot
                    e_boundary += (mx * sw0 + my * sw1 + mz * sw2) * dt
                # the body takes minus the contact force and the attraction (before issue 21 it
                # took no attraction: a cohesive bed's pull on a wall, a blade, a servo was lost)
                slot_force[i, k, 0] = -fx
                slot_force[i, k, 1] = -fy
                slot_force[i, k, 2] = -fz
            for k in range(count):
                slot_key[i, k] = new_key[k]
                slot_body[i, k] = new_body[k]
                for f in range(N_HISTORY):
                    slot_history[i, k, f] = hist[k, f]
                for f in range(n_rolling):
                    slot_rolling[i, k, f] = roll[k, f]
                for d in range(3):
                    slot_normal[i, k, d] = new_n[k, d]
                    slot_point[i, k, d] = new_q[k, d]
            for k in range(count, n_old):  # slots freed this step
                slot_key[i, k] = KEY_EMPTY
                slot_body[i, k] = -1
                for d in range(3):
                    slot_force[i, k, d] = 0.0
            slip_work[i] += e_slip
            dashpot_work[i] += e_dashpot
            boundary_work[i] += e_boundary
        errors = 0
        if slot_overflows > 0:
            errors |= ERROR_FACET_SLOTS
        if candidate_overflows > 0:
            errors |= ERROR_FACET_CANDIDATES
        return errors

    return facet_forces


@njit(cache=True)
def body_resultants(slot_body, slot_force, slot_point, reference, n_bodies):
    """Resultant force (B, 3) and moment about ``reference`` (B, 3) on each boundary body."""
    out_force = np.zeros((n_bodies, 3))
    out_moment = np.zeros((n_bodies, 3))
    n, s = slot_body.shape
    for i in range(n):
        for k in range(s):
            b = slot_body[i, k]
            if b < 0:
                continue
            fx, fy, fz = slot_force[i, k, 0], slot_force[i, k, 1], slot_force[i, k, 2]
            rx = slot_point[i, k, 0] - reference[b, 0]
            ry = slot_point[i, k, 1] - reference[b, 1]
            rz = slot_point[i, k, 2] - reference[b, 2]
            out_force[b, 0] += fx
            out_force[b, 1] += fy
            out_force[b, 2] += fz
            out_moment[b, 0] += ry * fz - rz * fy
            out_moment[b, 1] += rz * fx - rx * fz
            out_moment[b, 2] += rx * fy - ry * fx
    return out_force, out_moment


@njit(cache=True)
def servo_plane_velocities(slot_body, slot_force, servo_planes, plane_normal, servo_force,
                           gain, max_speed, plane_velocity):  # fmt: skip
    """Set plane_velocity (W, 3) of each plane in servo_planes (K,) from the force the balls
    exert on it: speed = clip(gain (target - pushed), -cap, cap) along its normal, pushed the
    force against the normal (:func:`~dragline_sim.dem.boundaries.servo_velocity`, per plane).
    servo_force, gain, max_speed (W,): target (N), gain (m/s/N) and cap (m/s) of every plane.

    The forces are summed over the slots in the order :func:`body_resultants` uses, so a plane
    gets the same velocity as from its resultant; one compiled pass in place of the resultants'
    arrays and the numpy arithmetic of each step (a sixth of a small specimen's step).
    """
    n_planes = plane_normal.shape[0]
    total = np.zeros((n_planes, 3))
    n, s = slot_body.shape
    for i in range(n):
        for k in range(s):
            b = slot_body[i, k]
            if b < 0 or b >= n_planes:
                continue
            total[b, 0] += slot_force[i, k, 0]
            total[b, 1] += slot_force[i, k, 1]
            total[b, 2] += slot_force[i, k, 2]
    for w in servo_planes:
        pushed = -(
            total[w, 0] * plane_normal[w, 0]
            + total[w, 1] * plane_normal[w, 1]
            + total[w, 2] * plane_normal[w, 2]
        )
        cap = max_speed[w]
        speed = min(max(gain[w] * (servo_force[w] - pushed), -cap), cap)
        for d in range(3):
            plane_velocity[w, d] = speed * plane_normal[w, d]


@njit(cache=True, inline="always")
def _add_second_body_share(i, col_start, pair_force, pair_torque_j, force, torque):
    """Add to force/torque[i] what particle i receives as body j of its pairs (rows
    col_start[i]:col_start[i+1] of pair_force/pair_torque_j, in column order)."""
    fx = 0.0
    fy = 0.0
    fz = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for c in range(col_start[i], col_start[i + 1]):
        fx -= pair_force[c, 0]
        fy -= pair_force[c, 1]
        fz -= pair_force[c, 2]
        tx += pair_torque_j[c, 0]
        ty += pair_torque_j[c, 1]
        tz += pair_torque_j[c, 2]
    force[i, 0] += fx
    force[i, 1] += fy
    force[i, 2] += fz
    torque[i, 0] += tx
    torque[i, 1] += ty
    torque[i, 2] += tz


@njit(cache=True, parallel=True)
def gather_pair_forces(col_start, pair_force, pair_torque_j, force, torque):
    """Add to force/torque (N, 3) what each particle receives as body j of its pairs (used when
    there are no boundaries; otherwise :func:`facet_forces` does it in the same pass)."""
    for i in prange(force.shape[0]):
        _add_second_body_share(i, col_start, pair_force, pair_torque_j, force, torque)


@functools.cache
def strain_energy_for(law: ContactLaw, selection: LawSelection) -> Callable:
    """``contact_strain_energy(radius, row_start, pair_j, history, rolling, params, slot_body,
    slot_history, slot_rolling, body_params, body_law)``: the energy (J) stored in each
    particle's contacts (N,), its ball-ball pairs as first body under ``law``, then its facet
    slots under the selection's laws (eq. 3.15, from the histories of the last force
    evaluation; rolling springs and the cohesion potential of laws that have them). Per
    particle, so that the engine's sum is the same for any number of threads."""
    pair_energy = law.stored_energy
    slot_energy = selection.stored_energy

    @njit(cache=True, parallel=True)
    def contact_strain_energy(radius, row_start, pair_j, history, rolling, params, slot_body,
                              slot_history, slot_rolling, body_params, body_law):  # fmt: skip
        n = radius.shape[0]
        energy = np.zeros(n)
        ball = read_parameters(params)
        for i in prange(n):
            e = 0.0
            ri = radius[i]
            for p in range(row_start[i], row_start[i + 1]):
                spring, rolling_spring, cohesion = pair_energy(
                    ball, history, rolling, p, ri, radius[pair_j[p]]
                )
                e += spring
                e += rolling_spring
                e += cohesion
            for k in range(slot_body.shape[1]):
                b = slot_body[i, k]
                if b >= 0:
                    spring, rolling_spring, cohesion = slot_energy(
                        body_law[b], read_parameters(body_params[b]), slot_history[i],
                        slot_rolling[i], k, ri, math.inf,
                    )  # fmt: skip
                    e += spring
                    e += rolling_spring
                    e += cohesion
            energy[i] = e
        return energy

    return contact_strain_energy
