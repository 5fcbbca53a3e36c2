"""The host loop: owns the particle state and boundaries, calls the compiled kernels each step.

Typical use::

    sim = Simulation(position, radius, density=2500.0,
                     ball_model=LinearContactModel(effective_modulus=1e8, friction=0.5),
                     planes=box_walls((0, 0, 0), (0.4, 0.4, 1.0)))
    sim.run(10_000, progress=True)
    sim.energies(), sim.boundary_forces(), sim.save_checkpoint("run/state.npz")

A step (velocity Verlet): half kick + drift (kernel ``kick_drift``), move boundaries, rebuild the
neighbour lists when any particle moved more than half the skin, contact forces (ball-ball pairs,
then planes and mesh facets), second half kick with the blow-up check.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numba
import numpy as np

from dragline_sim.dem import forces, integrate, neighbours
from dragline_sim.dem.boundaries import Plane, RigidMotion, TriangleMesh
from dragline_sim.dem.contact import LinearContactModel, new_history
from dragline_sim.dem.history import (
    CONTACT_HISTORY,
    H_OVERLAP,
    N_HISTORY,
    N_ROLLING,
    ROLLING_HISTORY,
)
from dragline_sim.dem.law import compose_law, select_laws
from dragline_sim.dem.pieces import N_PARAMETERS
from dragline_sim.errors import (
    CheckpointError,
    ConfigError,
    DraglineSimError,
    SimulationBlowUpError,
)
from dragline_sim.files import atomic_path

# 3: rolling-resistance histories (version 2 files load without); 4: the history tables' column
# names in the metadata (files of versions 2 and 3 have the columns of version 3); 5: particle
# ids and the spatial-sort setting (older files: rows in input order, never sorted)
CHECKPOINT_VERSION = 5

# Arrays that make up the dynamic state; a checkpoint stores exactly these.
_STATE_ARRAYS = (
    "position", "velocity", "spin", "radius", "mass", "inertia", "force", "torque",
    "row_start", "pair_j", "col_start", "col_pair", "history", "position_at_build",
    "mesh_vertices_at_build", "cand_start", "cand_tri", "near_boundary",
    "rolling", "slot_key", "slot_history", "slot_rolling", "slot_normal", "slot_body",
    "slot_force", "slot_point",
    "slip_work", "dashpot_work", "boundary_work",
    "plane_point", "plane_normal", "plane_velocity", "plane_point_at_build", "particle_id",
)  # fmt: skip

# State arrays with one row per particle: a spatial sort moves their rows together.
_PARTICLE_ARRAYS = (
    "position", "velocity", "spin", "radius", "mass", "inertia", "force", "torque",
    "position_at_build", "slot_key", "slot_history", "slot_rolling", "slot_normal", "slot_body",
    "slot_force", "slot_point", "slip_work", "dashpot_work", "boundary_work", "particle_id",
)  # fmt: skip


class Simulation:
    """A DEM run of spheres against planes and triangle meshes.

    position (N, 3) m; radius (N,) m; density kg/m^3 (scalar or (N,)); velocity/spin (N, 3) m/s,
    rad/s. ball_model: ball-ball contacts; wall_model: ball-facet contacts of boundaries without
    their own model (default: ball_model). dt: time step (s), default time_step_safety times the
    critical step sqrt(m/k). skin: Verlet skin (m), default 0.4 mean radius. speed_limit: a
    particle faster than this (m/s) stops the run as a blow-up (default: half the smallest
    radius per step). facet_slots: most facet contacts one ball keeps at once.

    spatial_sort_every: re-order the particles' rows by grid cell at the first neighbour build
    and at every k-th rebuild after it (0: never; LIGGGHTS's ``atom_modify sort`` does the
    same every 1,000 steps). Neighbours then sit near each other in memory and the force loops
    run faster (``bench/dem_order.py``), but rows move: ``particle_id[row]`` is the particle's
    index in the arrays given here, and per-particle arrays a caller keeps must be re-indexed
    (``values[sim.particle_id]``). Results equal an unsorted run's to rounding (the pairs'
    forces are summed in another order).
    """

    def __init__(
        self,
        position: np.ndarray,
        radius: np.ndarray,
        density: float | np.ndarray,
        *,
        ball_model: LinearContactModel,
        wall_model: LinearContactModel | None = None,
        velocity: np.ndarray | None = None,
        spin: np.ndarray | None = None,
        planes: Sequence[Plane] = (),
        meshes: Sequence[TriangleMesh] = (),
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        dt: float | None = None,
        time_step_safety: float = 0.1,
        skin: float | None = None,
        local_damping: float = 0.0,
        speed_limit: float | None = None,
        facet_slots: int = 8,
        spatial_sort_every: int = 0,
        threads: int | None = None,
    ) -> None:
        if threads is not None:
            numba.set_num_threads(int(threads))
        position = np.array(position, dtype=float, order="C")
        n = position.shape[0]
        if position.ndim != 2 or position.shape[1] != 3:
            raise ConfigError(f"position must have shape (N, 3), got {position.shape}")
        radius = np.array(np.broadcast_to(np.asarray(radius, dtype=float), (n,)), order="C")
        density = np.broadcast_to(np.asarray(density, dtype=float), (n,))
        for name, array in (("position", position), ("radius", radius), ("density", density)):
            if not np.all(np.isfinite(array)):
                raise ConfigError(
                    f"{name} holds NaN or inf (first at {np.argmin(np.isfinite(array))})"
                )
        if n and (radius.min() <= 0 or density.min() <= 0):
            raise ConfigError("radii and densities must be positive")
        if not 0 <= local_damping < 1:
            raise ConfigError(f"local_damping must be in [0, 1), got {local_damping}")
        if int(spatial_sort_every) != spatial_sort_every or spatial_sort_every < 0:
            raise ConfigError(
                f"spatial_sort_every must be a whole number >= 0, got {spatial_sort_every}"
            )
        self.spatial_sort_every = int(spatial_sort_every)
        self.ball_model = ball_model
        self.wall_model = wall_model or ball_model
        self.planes = list(planes)
        self.meshes = list(meshes)
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        self.local_damping = float(local_damping)
        self.time = 0.0
        self.step_count = 0
        self.rebuilds = 0

        self.position = position
        self.radius = radius
        self.mass = np.ascontiguousarray(4.0 / 3.0 * math.pi * radius**3 * density)
        self.inertia = 0.4 * self.mass * radius**2
        self.velocity = _field(velocity, n, "velocity")
        self.spin = _field(spin, n, "spin")
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self.slip_work = np.zeros(n)
        self.dashpot_work = np.zeros(n)
        self.boundary_work = np.zeros(n)
        self.particle_id = np.arange(n, dtype=np.int64)

        self.plane_point = np.array([p.point for p in self.planes], dtype=float).reshape(-1, 3)
        self.plane_normal = np.array([p.normal for p in self.planes], dtype=float).reshape(-1, 3)
        self.plane_velocity = np.array([p.velocity for p in self.planes], dtype=float).reshape(
            -1, 3
        )
        self._init_parameters()
        self._prepare_meshes()

        self.dt = float(dt) if dt is not None else time_step_safety * self.critical_time_step()
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ConfigError(f"time step must be positive and finite, got {self.dt}")
        mean_radius = float(radius.mean()) if n else 1.0
        self.skin = float(skin) if skin is not None else 0.4 * mean_radius
        min_radius = float(radius.min()) if n else 1.0
        self.speed_limit = speed_limit or 0.5 * min_radius / self.dt

        self.slot_key = np.full((n, facet_slots), forces.KEY_EMPTY, dtype=np.int64)
        self.slot_history = np.zeros((n, facet_slots, N_HISTORY))
        # rolling-history slots only when a boundary's model has rolling resistance (width 0
        # otherwise: 6 floats per slot less memory and copying; the facet kernel reads the width)
        self.slot_rolling = np.zeros((n, facet_slots, self._facet_rolling_width()))
        self.slot_normal = np.zeros((n, facet_slots, 3))
        self.slot_body = np.full((n, facet_slots), -1, dtype=np.int64)
        self.slot_force = np.zeros((n, facet_slots, 3))
        self.slot_point = np.zeros((n, facet_slots, 3))
        self.history = new_history(0)
        self.rolling = np.zeros((0, N_ROLLING))
        self._rebuild(first=True)
        self._compute_forces(dt=0.0)  # forces at t = 0: springs as given, no increment yet
        self._apply_servos()

    # --- set-up ---------------------------------------------------------------------------
    def _init_parameters(self) -> None:
        """Contact laws and their parameters (ball-ball, and one row per boundary), the
        compiled loops that apply them, and the servo settings."""
        self._ball_law = compose_law(self.ball_model.choices)
        self._ball_params = np.array(self.ball_model.parameters())  # (N_PARAMETERS,)
        models = [b.model or self.wall_model for b in [*self.planes, *self.meshes]]
        # the boundaries' distinct laws; the facet loop picks body b's by _body_law[b]
        variants = list(dict.fromkeys(m.choices for m in models)) or [self.wall_model.choices]
        self._facet_laws = select_laws(tuple(variants))
        self._body_law = np.array([variants.index(m.choices) for m in models], dtype=np.int64)
        self._body_params = np.array([m.parameters() for m in models]).reshape(-1, N_PARAMETERS)
        self._pair_forces = forces.pair_forces_for(self._ball_law)
        self._facet_forces = forces.facet_forces_for(self._facet_laws)
        self._strain_energy = forces.strain_energy_for(self._ball_law, self._facet_laws)
        self._init_servos()

    def _facet_rolling_width(self) -> int:
        """Rolling-history columns a facet slot needs: N_ROLLING if any boundary's contact
        model has rolling resistance, else 0."""
        rolling = any(
            (b.model or self.wall_model).has_rolling_resistance
            for b in [*self.planes, *self.meshes]
        )
        return N_ROLLING if rolling else 0

    def _init_servos(self) -> None:
        """Servo targets (W,) N (NaN: no servo), gains and speed caps of the planes."""
        self.plane_servo_force = np.array(
            [np.nan if p.servo_force_n is None else p.servo_force_n for p in self.planes]
        )
        self._servo_gain = np.array([p.servo_gain_m_per_s_per_n for p in self.planes])
        self._servo_max_speed = np.array([p.servo_max_speed_m_per_s for p in self.planes])
        self._servo_planes = np.array(
            [k for k, p in enumerate(self.planes) if p.servo_force_n is not None], dtype=np.int64
        )

    def _apply_servos(self) -> None:
        """Set each servo plane's velocity from the force the particles now exert on it:
        :func:`~dragline_sim.dem.boundaries.servo_velocity` for all servo planes at once, in
        one compiled pass (:func:`forces.servo_plane_velocities`; it runs every step)."""
        if not len(self._servo_planes):
            return
        forces.servo_plane_velocities(
            self.slot_body, self.slot_force, self._servo_planes, self.plane_normal,
            self.plane_servo_force, self._servo_gain, self._servo_max_speed,
            self.plane_velocity,
        )  # fmt: skip

    def _prepare_meshes(self) -> None:
        """Concatenate meshes into global vertex/face/edge arrays for the facet kernel."""
        faces, face_edges, face_mesh = [], [], []
        v_offset = e_offset = 0
        for m, mesh in enumerate(self.meshes):
            faces.append(mesh.faces + v_offset)
            face_edges.append(mesh.face_edges + e_offset)
            face_mesh.append(np.full(len(mesh.faces), m, dtype=np.int64))
            v_offset += len(mesh.vertices)
            e_offset += len(mesh.edges)
        self._faces = np.ascontiguousarray(
            np.concatenate(faces) if faces else np.zeros((0, 3), np.int64)
        )
        self._face_edges = np.ascontiguousarray(
            np.concatenate(face_edges) if face_edges else np.zeros((0, 3), np.int64)
        )
        self._face_mesh = np.concatenate(face_mesh) if face_mesh else np.zeros(0, np.int64)
        self._edge_faces, self._vertex_face_start, self._vertex_faces = _adjacency(
            self._faces, self._face_edges, e_offset, v_offset
        )
        self._update_meshes()
        self.mesh_vertices_at_build = self._vertices.copy()

    def _update_meshes(self) -> None:
        m = len(self.meshes)
        self.mesh_velocity = np.zeros((m, 3))
        self.mesh_spin = np.zeros((m, 3))
        self.mesh_center = np.zeros((m, 3))
        vertices = []
        for k, mesh in enumerate(self.meshes):
            rotation, translation, velocity, spin = mesh.motion.state(self.time)
            center = mesh.motion.center
            vertices.append((mesh.vertices - center) @ rotation.T + center + translation)
            self.mesh_velocity[k] = velocity
            self.mesh_spin[k] = spin
            self.mesh_center[k] = center + translation
        self._vertices = np.ascontiguousarray(
            np.concatenate(vertices) if vertices else np.zeros((0, 3))
        )
        if len(self._faces):
            tri = self._vertices[self._faces]
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            self._face_normal = np.ascontiguousarray(
                normal / np.linalg.norm(normal, axis=1)[:, None]
            )
        else:
            self._face_normal = np.zeros((0, 3))

    def critical_time_step(self) -> float:
        """sqrt(m/k) minimised over particles, k the stiffest ball-ball or ball-facet spring."""
        ball = self.ball_model.self_stiffness(self.radius)
        wall = np.zeros(len(self.radius))
        for model in {b.model or self.wall_model for b in [*self.planes, *self.meshes]}:
            wall = np.maximum(wall, model.self_stiffness(self.radius, facet=True))
        return integrate.critical_time_step(self.mass, self.radius, ball, wall)

    # --- stepping ---------------------------------------------------------------------------
    def _rebuild(self, first: bool = False) -> None:
        if self.spatial_sort_every and self.rebuilds % self.spatial_sort_every == 0:
            self._sort_spatially(first)
        # one scan when the longest row of the last list, with room to grow, still holds
        longest = int(np.diff(self.row_start).max(initial=0)) if not first else 0
        row_start, pair_j, col_start, col_pair = neighbours.build_pair_list(
            self.position, self.radius, self.skin, row_guess=longest + 4 if longest else 0
        )
        # rolling-spring rows exist only for a ball model with rolling resistance: otherwise
        # every rebuild would zero P x 6 floats for nothing (an estimate, not measured: about
        # 15 MB at 40,000 particles)
        rolling = self.ball_model.has_rolling_resistance
        if first:
            self.history = new_history(len(pair_j))
            self.rolling = np.zeros((len(pair_j) if rolling else 0, N_ROLLING))
        else:
            self.history = neighbours.carry_history(
                self.row_start, self.pair_j, self.history, row_start, pair_j
            )
            if rolling:
                self.rolling = neighbours.carry_rows(
                    self.row_start, self.pair_j, self.rolling, row_start, pair_j, -1
                )
        self.row_start, self.pair_j, self.col_start, self.col_pair = (
            row_start,
            pair_j,
            col_start,
            col_pair,
        )
        self._allocate_pair_buffers()
        self.position_at_build = self.position.copy()
        self.mesh_vertices_at_build = self._vertices.copy()
        triangles = self._vertices[self._faces] if len(self._faces) else np.zeros((0, 3, 3))
        self.cand_start, self.cand_tri = neighbours.build_triangle_candidates(
            self.position, self.radius, triangles, self.skin
        )
        # a ball may touch a plane before the next rebuild if it is within R + skin of it now
        # (balls and planes each move less than skin/2 between rebuilds), plus the facet kernel's
        # near margin of 0.1 R, kept so that eq. 3.11 sees the gap
        reach = self.skin + forces.NEAR_MARGIN * float(self.radius.max(initial=0.0))
        self.near_boundary = neighbours.near_planes(
            self.position,
            self.radius,
            reach,
            self.plane_point,
            self.plane_normal,
            np.diff(self.cand_start) > 0,
        )
        self.plane_point_at_build = self.plane_point.copy()
        self.rebuilds += 1

    def _sort_spatially(self, first: bool) -> None:
        """Move every particle's rows into grid-cell order (cells of the neighbour search's
        size), and the pair list with its histories into the new labels, so that the rebuild
        that follows carries every contact's history as if nothing had moved."""
        cell = 2.0 * float(self.radius.max(initial=0.0)) + self.skin
        order = neighbours.spatial_order(self.position, cell)
        if np.array_equal(order, np.arange(len(order))):
            return
        for name in _PARTICLE_ARRAYS:
            if hasattr(self, name):  # position_at_build is made by the first build itself
                setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))
        if first:
            return
        new_of_old = np.empty_like(order)
        new_of_old[order] = np.arange(len(order))
        tables = [self.history]
        signs = [CONTACT_HISTORY.swap_sign]
        if len(self.rolling):
            tables.append(self.rolling)
            signs.append(ROLLING_HISTORY.swap_sign)
        self.row_start, self.pair_j, moved = neighbours.relabel_pairs(
            self.row_start, self.pair_j, tuple(tables), tuple(signs), new_of_old
        )
        self.history = moved[0]
        if len(self.rolling):
            self.rolling = moved[1]

    def _allocate_pair_buffers(self) -> None:
        """Per-pair buffers of the j-side forces, in column order (see forces.pair_forces)."""
        n_pairs = len(self.pair_j)
        self._pair_slot = np.empty(n_pairs, dtype=np.int64)
        self._pair_slot[self.col_pair] = np.arange(n_pairs)
        self._pair_force = np.zeros((n_pairs, 3))
        self._pair_torque_j = np.zeros((n_pairs, 3))

    def _compute_forces(self, dt: float | None = None) -> None:
        """Contact forces at the current positions; ``dt`` is the step whose relative motion
        loads the springs (default: the time step; 0 at construction)."""
        dt = self.dt if dt is None else dt
        self._pair_forces(
            self.position, self.velocity, self.spin, self.radius, self.mass, self.inertia,
            self.row_start, self.pair_j, self._pair_slot, self.history, self.rolling,
            self._ball_params, dt, self._pair_force, self._pair_torque_j, self.force,
            self.torque, self.slip_work, self.dashpot_work,
        )  # fmt: skip
        if len(self.plane_point) or len(self._faces):
            errors = self._facet_forces(
                self.position,
                self.velocity,
                self.spin,
                self.radius,
                self.mass,
                dt,
                self.plane_point,
                self.plane_normal,
                self.plane_velocity,
                self._vertices,
                self._faces,
                self._face_edges,
                self._face_mesh,
                self._face_normal,
                self._edge_faces,
                self._vertex_face_start,
                self._vertex_faces,
                self.mesh_velocity,
                self.mesh_spin,
                self.mesh_center,
                self.cand_start,
                self.cand_tri,
                self.near_boundary,
                self._body_params,
                self._body_law,
                self.slot_key,
                self.slot_history,
                self.slot_rolling,
                self.slot_normal,
                self.slot_body,
                self.slot_force,
                self.slot_point,
                self.inertia,
                self.force,
                self.torque,
                self.slip_work,
                self.dashpot_work,
                self.boundary_work,
                numba.config.NUMBA_NUM_THREADS,
                self.col_start,
                self._pair_force,
                self._pair_torque_j,
            )
        else:
            forces.gather_pair_forces(
                self.col_start, self._pair_force, self._pair_torque_j, self.force, self.torque
            )
            errors = 0
        if errors & forces.ERROR_FACET_SLOTS:
            raise DraglineSimError(
                f"step {self.step_count}: a particle touched more boundary facets than its "
                f"{self.slot_key.shape[1]} contact slots; pass a larger facet_slots, or coarsen "
                "the mesh where balls are smaller than its triangles"
            )
        if errors & forces.ERROR_FACET_CANDIDATES:
            raise DraglineSimError(
                f"step {self.step_count}: more than {forces.MAX_MESH_CANDIDATES} mesh features "
                "lie within reach of one particle; coarsen the mesh (its triangles are much "
                "smaller than the particles)"
            )

    def step(self, steps: int = 1) -> None:
        """Advance ``steps`` time steps; on return velocities are at the last whole step.

        Between steps of one call the second half kick of a step and the first of the next
        run as one sweep (:func:`integrate.kick_kick_drift`), with identical results.
        """
        steps = int(steps)
        for k in range(steps):
            if k == 0:
                moved2 = integrate.kick_drift(
                    self.position, self.velocity, self.spin, self.force, self.torque,
                    self.mass, self.inertia, self.gravity, self.dt, self.local_damping,
                    self.position_at_build,
                )  # fmt: skip
            else:
                bad, moved2 = integrate.kick_kick_drift(
                    self.position, self.velocity, self.spin, self.force, self.torque,
                    self.mass, self.inertia, self.gravity, self.dt, self.local_damping,
                    self.position_at_build, self.speed_limit,
                )  # fmt: skip
                self._end_step(bad)
            self._move_and_compute_forces(moved2)
        if steps > 0:
            bad = integrate.kick(
                self.velocity, self.spin, self.force, self.torque, self.mass, self.inertia,
                self.gravity, self.dt, self.local_damping, self.speed_limit,
            )  # fmt: skip
            self._end_step(bad)

    def _move_and_compute_forces(self, moved2: float) -> None:
        """After the drift: move the boundaries, rebuild the lists if needed, compute forces."""
        dt = self.dt
        self.time += dt
        rebuild = moved2 > (0.5 * self.skin) ** 2
        if len(self.plane_point):
            plane_moved = integrate.drift_planes(
                self.plane_point, self.plane_velocity, self.plane_normal,
                self.plane_point_at_build, dt,
            )  # fmt: skip
            rebuild = rebuild or plane_moved > 0.5 * self.skin
        if self.meshes:
            self._update_meshes()
            if len(self._vertices):
                mesh_moved = np.max(np.abs(self._vertices - self.mesh_vertices_at_build))
                rebuild = rebuild or math.sqrt(3.0) * mesh_moved > 0.5 * self.skin
        if rebuild:
            self._rebuild()
        self._compute_forces()
        self._apply_servos()

    def _end_step(self, bad: int) -> None:
        """Count a finished step; raise if the kick found particles over the speed limit."""
        self.step_count += 1
        if bad:
            speed = np.linalg.norm(self.velocity, axis=1)
            worst = int(np.argmax(np.where(np.isfinite(speed), speed, np.inf)))
            raise SimulationBlowUpError(
                f"blow-up at step {self.step_count} (t = {self.time:.6g} s): {bad} particle(s) "
                f"with NaN or speed over {self.speed_limit:.3g} m/s, first index {worst}. "
                "Reduce dt (time_step_safety), check stiffness units, or look for overlapping "
                "initial positions.",
                step=self.step_count,
                time_s=self.time,
                particle_index=worst,
            )

    def run(
        self,
        steps: int,
        *,
        every: int = 0,
        callback: Callable[[Simulation], None] | None = None,
        progress: bool = False,
        description: str = "DEM",
    ) -> None:
        """Advance ``steps`` steps, calling ``callback(self)`` every ``every`` steps."""
        from tqdm import tqdm

        bar = tqdm(total=steps, desc=description, unit="step", disable=not progress)
        chunk = every if every > 0 else max(1, min(steps, 1000))
        done = 0
        with bar:
            while done < steps:
                k = min(chunk, steps - done)
                self.step(k)
                done += k
                bar.update(k)
                if callback is not None and every > 0:
                    callback(self)

    def scale_radii(self, factor: float | np.ndarray) -> None:
        """Grow or shrink every radius by ``factor`` keeping densities (radius expansion).

        Masses and inertias follow; stiffness from E* follows the new radii automatically.
        An (N,) factor is per row (rows are in input order unless ``spatial_sort_every``
        re-orders them: see ``particle_id``).
        """
        automatic_limit = math.isclose(self.speed_limit, 0.5 * float(self.radius.min()) / self.dt)
        density = self.mass / (4.0 / 3.0 * math.pi * self.radius**3)
        self.radius = np.ascontiguousarray(self.radius * factor)
        self.mass = np.ascontiguousarray(4.0 / 3.0 * math.pi * self.radius**3 * density)
        self.inertia = 0.4 * self.mass * self.radius**2
        if automatic_limit:  # the default limit follows the radii; a user's limit stays
            self.speed_limit = 0.5 * float(self.radius.min()) / self.dt
        self._rebuild()  # forces follow at the next step

    def max_speed(self) -> float:
        """Largest particle speed (m/s)."""
        return float(np.sqrt((self.velocity**2).sum(axis=1).max())) if len(self.radius) else 0.0

    # --- observables ------------------------------------------------------------------------
    def strain_energy(self) -> np.ndarray:
        """Energy (J) stored in each particle's contact springs (N,), eq. 3.15: its ball-ball
        pairs as first body, and its boundary contacts (rolling springs included)."""
        return self._strain_energy(
            self.radius, self.row_start, self.pair_j, self.history, self.rolling,
            self._ball_params, self.slot_body, self.slot_history, self.slot_rolling,
            self._body_params, self._body_law,
        )  # fmt: skip

    def energies(self) -> dict[str, float]:
        """Energy terms (J). ``balance`` = kinetic + rotational + potential + strain + slip work
        + dashpot work - boundary work: constant up to integration error (eq. 3.15-3.18)."""
        kinetic, rotational, potential = integrate.mechanical_energy(
            self.position, self.velocity, self.spin, self.mass, self.inertia, self.gravity
        )
        terms = {
            "kinetic": kinetic,
            "rotational": rotational,
            "potential": potential,
            "strain": float(self.strain_energy().sum()),
            "slip_work": float(self.slip_work.sum()),
            "dashpot_work": float(self.dashpot_work.sum()),
            "boundary_work": float(self.boundary_work.sum()),
        }
        terms["balance"] = (
            sum(v for k, v in terms.items() if k != "boundary_work") - terms["boundary_work"]
        )
        return terms

    def boundary_forces(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Resultant (force (3,) N, moment (3,) N m) that the particles exert on each boundary.

        Moments are about the plane's point, or the mesh's current motion centre.
        """
        force, moment = self._body_resultants()
        return {name: (force[k], moment[k]) for k, name in enumerate(self.boundary_names)}

    def _body_resultants(self) -> tuple[np.ndarray, np.ndarray]:
        """(force (B, 3), moment (B, 3)) on planes then meshes, in boundary order."""
        reference = np.concatenate([self.plane_point, self.mesh_center]).reshape(-1, 3)
        return forces.body_resultants(
            self.slot_body, self.slot_force, self.slot_point, reference, len(reference)
        )

    def mesh_surface(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All meshes at the current time: world vertices (V, 3) m, faces (F, 3) into them, and
        each face's mesh index (F,)."""
        return self._vertices.copy(), self._faces.copy(), self._face_mesh.copy()

    @property
    def boundary_names(self) -> list[str]:
        """Names of the planes then the meshes, made unique by a numeric suffix if repeated."""
        names, seen = [], {}
        for body in [*self.planes, *self.meshes]:
            count = seen.get(body.name, 0)
            seen[body.name] = count + 1
            names.append(body.name if count == 0 else f"{body.name}_{count}")
        return names

    def contact_count(self) -> int:
        """Number of ball-ball contacts with positive overlap."""
        return int(np.count_nonzero(self.history[:, H_OVERLAP] > 0))

    # --- checkpoint -------------------------------------------------------------------------
    def save_checkpoint(self, path: str | Path) -> Path:
        """Write the whole state (particles, walls, meshes, contact history, time) to ``.npz``.

        The file is written to a temporary name and renamed, so a crash never leaves a
        half-written checkpoint in place of a good one.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in _STATE_ARRAYS}
        for k, mesh in enumerate(self.meshes):
            arrays[f"mesh{k}_vertices"] = mesh.vertices
            arrays[f"mesh{k}_faces"] = mesh.faces
        meta = {
            "version": CHECKPOINT_VERSION,
            "history_columns": CONTACT_HISTORY.names,
            "rolling_columns": ROLLING_HISTORY.names,
            "time": self.time,
            "step_count": self.step_count,
            "rebuilds": self.rebuilds,
            "spatial_sort_every": self.spatial_sort_every,
            "dt": self.dt,
            "skin": self.skin,
            "speed_limit": self.speed_limit,
            "local_damping": self.local_damping,
            "gravity": self.gravity.tolist(),
            "ball_model": dataclasses.asdict(self.ball_model),
            "wall_model": dataclasses.asdict(self.wall_model),
            "planes": [
                {
                    "name": p.name,
                    "model": _model_dict(p.model),
                    "servo_force_n": None if np.isnan(target) else float(target),
                    "servo_gain_m_per_s_per_n": p.servo_gain_m_per_s_per_n,
                    "servo_max_speed_m_per_s": p.servo_max_speed_m_per_s,
                }
                for p, target in zip(self.planes, self.plane_servo_force, strict=True)
            ],
            "meshes": [
                {"name": m.name, "model": _model_dict(m.model), "motion": _motion_dict(m.motion)}
                for m in self.meshes
            ],
        }
        arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        with atomic_path(path) as tmp:  # a kill leaves the previous checkpoint whole
            np.savez(tmp, **arrays)
        return path

    @classmethod
    def load_checkpoint(cls, path: str | Path, threads: int | None = None) -> Simulation:
        """Resume from :meth:`save_checkpoint`; the continued run equals an uninterrupted one."""
        path = Path(path)
        try:
            with np.load(path) as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
            raise CheckpointError(f"cannot read checkpoint {path}: {err}") from err
        try:
            meta = json.loads(arrays.pop("meta_json").tobytes().decode())
        except (KeyError, ValueError) as err:
            raise CheckpointError(f"{path} is not a dragline checkpoint (no metadata)") from err
        if meta.get("version") not in (2, 3, 4, CHECKPOINT_VERSION):
            raise CheckpointError(f"{path}: checkpoint version {meta.get('version')} unsupported")
        if meta["version"] == 2 and "slot_history" in arrays and "pair_j" in arrays:
            # written before rolling resistance: its (absent) histories were all zero
            arrays["rolling"] = np.zeros((0, N_ROLLING))  # the model then had none
            arrays["slot_rolling"] = np.zeros((*arrays["slot_history"].shape[:2], 0))
        if meta["version"] < 5 and "position" in arrays:  # rows in input order, never sorted
            arrays.setdefault("particle_id", np.arange(len(arrays["position"]), dtype=np.int64))
        missing = [name for name in _STATE_ARRAYS if name not in arrays]
        if missing:
            raise CheckpointError(f"{path} lacks arrays {missing}: truncated or foreign file")
        _adopt_history_columns(arrays, meta, path)
        planes = [
            Plane(
                point=arrays["plane_point"][k],
                normal=arrays["plane_normal"][k],
                velocity=arrays["plane_velocity"][k],
                model=_model_from(p["model"]),
                name=p["name"],
                servo_force_n=p["servo_force_n"],
                servo_gain_m_per_s_per_n=p["servo_gain_m_per_s_per_n"],
                servo_max_speed_m_per_s=p["servo_max_speed_m_per_s"],
            )
            for k, p in enumerate(meta["planes"])
        ]
        meshes = [
            TriangleMesh(
                vertices=arrays[f"mesh{k}_vertices"],
                faces=arrays[f"mesh{k}_faces"],
                name=m["name"],
                model=_model_from(m["model"]),
                motion=RigidMotion(
                    **{
                        key: (None if v is None else np.asarray(v))
                        for key, v in m["motion"].items()
                    }
                ),
            )
            for k, m in enumerate(meta["meshes"])
        ]
        sim = cls.__new__(cls)
        if threads is not None:
            numba.set_num_threads(int(threads))
        sim.ball_model = LinearContactModel(**meta["ball_model"])
        sim.wall_model = LinearContactModel(**meta["wall_model"])
        sim.planes, sim.meshes = planes, meshes
        sim.gravity = np.asarray(meta["gravity"], dtype=float)
        sim.local_damping = meta["local_damping"]
        sim.time, sim.step_count, sim.rebuilds = meta["time"], meta["step_count"], meta["rebuilds"]
        sim.dt, sim.skin, sim.speed_limit = meta["dt"], meta["skin"], meta["speed_limit"]
        sim.spatial_sort_every = int(meta.get("spatial_sort_every", 0))
        for name in _STATE_ARRAYS:
            setattr(sim, name, np.ascontiguousarray(arrays[name]))
        sim._init_parameters()
        if sim.slot_rolling.shape[2] < sim._facet_rolling_width():
            raise CheckpointError(
                f"{path}: its boundaries have rolling resistance but no rolling histories"
            )
        build_vertices = sim.mesh_vertices_at_build
        sim._prepare_meshes()
        sim.mesh_vertices_at_build = build_vertices
        sim._allocate_pair_buffers()
        return sim


def _adopt_history_columns(arrays: dict, meta: dict, path: Path) -> None:
    """Lay the checkpoint's history tables out as this version's, matching columns by name
    (files before version 4 name none: theirs are those of version 3, today's)."""
    tables = (
        (CONTACT_HISTORY, "history_columns", ("history", "slot_history")),
        (ROLLING_HISTORY, "rolling_columns", ("rolling", "slot_rolling")),
    )
    for layout, key, names in tables:
        columns = meta.get(key, layout.names)
        for name in names:
            table = arrays[name]
            if table.shape[-1] == 0:  # no rolling histories (a model without rolling)
                continue
            if table.shape[-1] != len(columns):
                raise CheckpointError(
                    f"{path}: {name} has {table.shape[-1]} columns, its metadata names "
                    f"{len(columns)}: a damaged file"
                )
            try:
                arrays[name] = layout.adopt(table, columns)
            except KeyError as err:
                raise CheckpointError(
                    f"{path}: {name} holds columns this version does not know ({err}); "
                    "resume it with the version that wrote it"
                ) from err


def _adjacency(faces: np.ndarray, face_edges: np.ndarray, n_edges: int, n_vertices: int):
    """Faces around each edge ((E, 2), -1 where an edge has one face) and each vertex (CSR).

    A mesh edge shared by more than two faces (non-manifold) keeps its first two.
    """
    edge_faces = np.full((n_edges, 2), -1, dtype=np.int64)
    for f, edges in enumerate(face_edges):
        for e in edges:
            side = 0 if edge_faces[e, 0] < 0 else 1
            if edge_faces[e, side] < 0:
                edge_faces[e, side] = f
    owner = np.repeat(np.arange(len(faces), dtype=np.int64), 3)
    flat = faces.reshape(-1)
    order = np.argsort(flat, kind="stable")
    counts = np.bincount(flat, minlength=n_vertices)
    start = np.zeros(n_vertices + 1, dtype=np.int64)
    np.cumsum(counts, out=start[1:])
    return edge_faces, start, np.ascontiguousarray(owner[order])


def _field(value, n: int, name: str) -> np.ndarray:
    if value is None:
        return np.zeros((n, 3))
    array = np.array(value, dtype=float, order="C").reshape(n, 3)
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} holds NaN or inf")
    return array


def _model_dict(model: LinearContactModel | None) -> dict | None:
    return None if model is None else dataclasses.asdict(model)


def _model_from(data: dict | None) -> LinearContactModel | None:
    return None if data is None else LinearContactModel(**data)


def _motion_dict(motion: RigidMotion) -> dict:
    out = {}
    for f in dataclasses.fields(motion):
        value = getattr(motion, f.name)
        out[f.name] = None if value is None else np.asarray(value).tolist()
    return out
