"""Boundaries: infinite planes (axis-aligned walls are planes too) and triangle meshes.

Plain dataclasses and their packing into flat arrays for compiled code. A plane's ``normal``
points into the particles' side. A mesh is rigid and moves by a prescribed :class:`RigidMotion`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.geometry import rotation_matrix
from dragline_sim.errors import ConfigError, MeshError


def _vector(value, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be three finite numbers, got {value!r}")
    return array


@dataclass
class Plane:
    """An infinite plane wall. ``velocity`` (m/s) translates it.

    point: a point on the plane (m); normal: towards the particles (normalised on creation).
    model: contact parameters for ball-plane contacts (None: the simulation's wall model).
    Servo control (a triaxial cell's walls): with ``servo_force_n`` set, the engine sets the
    wall's velocity along its normal every step from the compressive force the particles exert
    on it (:func:`servo_velocity`); a caller may change ``Simulation.plane_servo_force[k]``
    between steps to follow a stress target as the wall area changes.
    """

    point: np.ndarray
    normal: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    model: LinearContactModel | None = None
    name: str = "plane"
    servo_force_n: float | None = None
    servo_gain_m_per_s_per_n: float = 0.0
    servo_max_speed_m_per_s: float = math.inf

    def __post_init__(self) -> None:
        self.point = _vector(self.point, f"plane {self.name!r} point")
        self.velocity = _vector(self.velocity, f"plane {self.name!r} velocity")
        normal = _vector(self.normal, f"plane {self.name!r} normal")
        length = float(np.linalg.norm(normal))
        if length == 0.0:
            raise ConfigError(f"plane {self.name!r} has a zero normal")
        self.normal = normal / length
        if self.servo_force_n is not None and not (
            self.servo_gain_m_per_s_per_n > 0 and self.servo_max_speed_m_per_s > 0
        ):
            raise ConfigError(
                f"plane {self.name!r}: a servo needs servo_gain_m_per_s_per_n > 0 and "
                "servo_max_speed_m_per_s > 0"
            )


def box_walls(lo, hi, model: LinearContactModel | None = None, top: bool = False) -> list[Plane]:
    """Axis-aligned walls of a box [lo, hi] (m): floor, four sides, and a lid if ``top``."""
    lo = _vector(lo, "box lo")
    hi = _vector(hi, "box hi")
    if np.any(hi <= lo):
        raise ConfigError(f"box hi {hi} must exceed lo {lo} on every axis")
    walls = []
    names = "xyz"
    for axis in range(3):
        if axis == 2 and not top:
            sides = [(lo, 1.0)]
        else:
            sides = [(lo, 1.0), (hi, -1.0)]
        for corner, sign in sides:
            normal = np.zeros(3)
            normal[axis] = sign
            label = ("min" if sign > 0 else "max") + "_" + names[axis]
            walls.append(Plane(point=corner.copy(), normal=normal, model=model, name=label))
    return walls


def servo_velocity(force_n: float, target_n: float, gain_m_per_s_per_n: float, max_speed: float):
    """Wall speed along its normal (m/s) that drives the contact force towards ``target_n``.

    A proportional servo as PFC's triaxial examples use: the wall moves into the particles while
    the force is below target and backs off above it, capped at ``max_speed``.
    """
    speed = gain_m_per_s_per_n * (target_n - force_n)
    return float(np.clip(speed, -max_speed, max_speed))


@dataclass
class RigidMotion:
    """Prescribed rigid motion: constant velocities, or piecewise-linear waypoints.

    x_world(t) = R(t) (x_local - center) + center + translation(t).
    With waypoints (times (K,) s, positions (K, 3) m, rotations (K, 3) rad as rotation vectors),
    the translation and rotation vector are interpolated linearly (exact for a fixed axis) and
    held at the last waypoint; otherwise translation = linear_velocity t and the rotation vector
    is angular_velocity t.
    """

    linear_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    times: np.ndarray | None = None
    positions: np.ndarray | None = None
    rotations: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.linear_velocity = _vector(self.linear_velocity, "linear_velocity")
        self.angular_velocity = _vector(self.angular_velocity, "angular_velocity")
        self.center = _vector(self.center, "center")
        if self.times is not None:
            self.times = np.asarray(self.times, dtype=float)
            k = self.times.shape[0]
            if k < 2 or np.any(np.diff(self.times) <= 0):
                raise ConfigError("waypoint times must be at least two, strictly increasing")
            self.positions = np.zeros((k, 3)) if self.positions is None else self.positions
            self.rotations = np.zeros((k, 3)) if self.rotations is None else self.rotations
            self.positions = np.asarray(self.positions, dtype=float).reshape(k, 3)
            self.rotations = np.asarray(self.rotations, dtype=float).reshape(k, 3)

    def _waypoint_state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        times = self.times
        if t >= times[-1]:
            return self.positions[-1], self.rotations[-1], np.zeros(3), np.zeros(3)
        if t <= times[0]:  # held at the first waypoint until its time
            return self.positions[0], self.rotations[0], np.zeros(3), np.zeros(3)
        else:
            k = int(np.searchsorted(times, t, side="right") - 1)
        span = times[k + 1] - times[k]
        w = (t - times[k]) / span
        velocity = (self.positions[k + 1] - self.positions[k]) / span
        spin = (self.rotations[k + 1] - self.rotations[k]) / span
        translation = self.positions[k] + w * (self.positions[k + 1] - self.positions[k])
        rotation = self.rotations[k] + w * (self.rotations[k + 1] - self.rotations[k])
        return translation, rotation, velocity, spin

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(R (3,3), translation (3,), linear velocity (3,), angular velocity (3,)) at t (s)."""
        if self.times is not None:
            translation, rotvec, velocity, spin = self._waypoint_state(t)
        else:
            translation = self.linear_velocity * t
            rotvec = self.angular_velocity * t
            velocity, spin = self.linear_velocity, self.angular_velocity
        return rotation_matrix(rotvec), translation, velocity, spin


@dataclass
class TriangleMesh:
    """A rigid triangle mesh wall. vertices: (V, 3) m in the mesh frame; faces: (F, 3) int.

    ``edges`` (E, 2) and ``face_edges`` (F, 3) (edge ids of AB, BC, CA) are derived on creation,
    so that a contact on an edge shared by two faces is counted once.
    """

    vertices: np.ndarray
    faces: np.ndarray
    name: str = "mesh"
    motion: RigidMotion = field(default_factory=RigidMotion)
    model: LinearContactModel | None = None
    edges: np.ndarray = field(init=False)
    face_edges: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(self.vertices, dtype=float)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        validate_mesh(self.vertices, self.faces, self.name)
        directed = self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        keyed = np.sort(directed, axis=1)
        self.edges, inverse = np.unique(keyed, axis=0, return_inverse=True)
        self.face_edges = inverse.reshape(-1, 3).astype(np.int64)

    @classmethod
    def load(cls, path: str | Path, scale: float = 1.0, **kwargs) -> TriangleMesh:
        """Load an STL/OBJ/PLY file with trimesh; ``scale`` converts file units to metres."""
        import trimesh

        path = Path(path)
        if not path.is_file():
            raise MeshError(f"mesh file {path} does not exist")
        try:
            loaded = trimesh.load(path, force="mesh", process=False)
        except Exception as err:  # trimesh raises many types for unreadable files
            raise MeshError(f"cannot read mesh {path}: {err}") from err
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise MeshError(f"{path} holds no triangles")
        if not np.all(np.isfinite(loaded.vertices)):
            raise MeshError(f"{path}: vertices contain NaN or inf; fix the file")
        mesh = trimesh.Trimesh(loaded.vertices * scale, loaded.faces, process=True)
        if len(mesh.faces) != len(loaded.faces):
            raise MeshError(
                f"{path}: {len(loaded.faces) - len(mesh.faces)} faces are degenerate or "
                "duplicated; remove them before use"
            )
        if not mesh.is_winding_consistent:
            raise MeshError(
                f"{path}: face winding is inconsistent (normals flip between neighbours); "
                "repair it (e.g. trimesh.repair.fix_winding) before use"
            )
        kwargs.setdefault("name", path.stem)
        return cls(vertices=mesh.vertices, faces=mesh.faces, **kwargs)

    def world_vertices(self, t: float) -> np.ndarray:
        rotation, translation, _, _ = self.motion.state(t)
        center = self.motion.center
        return (self.vertices - center) @ rotation.T + center + translation


MAX_MESH_EXTENT_M = 200.0  # larger is taken as a unit error (a 4 m bucket in mm spans 4000)


def validate_mesh(vertices: np.ndarray, faces: np.ndarray, name: str) -> None:
    """Raise MeshError for meshes the contact search would mishandle, saying what to fix."""
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
        raise MeshError(f"mesh {name!r}: vertices must have shape (V>=3, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise MeshError(f"mesh {name!r}: faces must have shape (F>=1, 3), got {faces.shape}")
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"mesh {name!r}: vertices contain NaN or inf")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(
            f"mesh {name!r}: a face refers to a vertex index outside 0..{len(vertices) - 1}"
        )
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    extent = float(np.max(np.ptp(vertices, axis=0)))
    degenerate = np.flatnonzero(area <= 1e-12 * max(extent, 1e-300) ** 2)
    if degenerate.size:
        raise MeshError(
            f"mesh {name!r}: {degenerate.size} degenerate (zero-area) faces, first "
            f"{degenerate[0]}; remove them (trimesh: mesh.update_faces(mesh.nondegenerate_faces()))"
        )
    if not 1e-4 <= extent <= MAX_MESH_EXTENT_M:
        raise MeshError(
            f"mesh {name!r} spans {extent:g} m: wrong units? pass scale= (e.g. 0.001 for mm)"
        )
