"""The walls of a simulation: the ``Wall`` objects, their motions and the kernels' arrays.

Python keeps one :class:`plugdem.engine.walls.Wall` per wall (name, material, pose,
velocity, motion, recorded history); the kernels read and move all walls' primitives at
once in a :class:`plugdem.engine.records.Walls` record, packed from the walls when they
change (:meth:`WallSet.pack`) and synchronised both ways around every chunk of compiled
steps.
"""

from __future__ import annotations

import pickle
import warnings
from collections.abc import Callable, Mapping

import numpy as np

from plugdem.engine import integrate as I
from plugdem.engine.records import Walls
from plugdem.engine.walls import (
    PRIM_TRI,
    PRIM_WIDTH,
    Wall,
    mesh_features,
    plane_primitive,
    rect_primitive,
    triangle_primitives,
)


class WallSet:
    """The walls (``Simulation._walls``).

    Attributes: ``by_name`` (name → ``Wall``; ``Simulation.walls``), ``ordered`` (the
    walls in the order of their index in the kernel arrays), ``arrays`` (the
    :class:`~plugdem.engine.records.Walls` record, None until first packed), ``dirty``
    (walls added or removed since the last pack) and ``next_chunk_steps`` (steps to a
    motion's next update: the interval whose middle its profile is sampled at,
    ``Motion._mid_time``).
    """

    def __init__(self):
        self.by_name: dict[str, Wall] = {}
        self.ordered: list[Wall] = []
        self.arrays: Walls | None = None
        self.dirty = True
        self.next_chunk_steps = 1

    def __len__(self) -> int:
        return len(self.ordered)

    # ------------------------------------------------------------------ building
    @staticmethod
    def plane(point, normal) -> tuple:
        """(kind, primitive types, rows, centre) of an infinite plane."""
        pt, row = plane_primitive(point, normal)
        return "plane", [pt], [row], row[0:3]

    @staticmethod
    def rectangle(center, normal, width: float, length: float, u_direction=None) -> tuple:
        """(kind, primitive types, rows, centre) of a bounded rectangular plate."""
        n = np.asarray(normal, dtype=float)
        if u_direction is None:
            u_direction = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 * np.linalg.norm(n) \
                else np.array([0, 1.0, 0])
        pt, row = rect_primitive(center, normal, u_direction, 0.5 * width, 0.5 * length)
        return "rectangle", [pt], [row], row[0:3]

    def add(self, name: str | None, material: str, kind: str, types, rows, center) -> Wall:
        """A new wall (named ``{kind}{index}`` when ``name`` is None)."""
        if name is None:
            name = f"{kind}{len(self.ordered)}"
        if name in self.by_name:
            raise ValueError(f"a wall named {name!r} exists already")
        wall = Wall(name, material, kind, types, np.asarray(rows), center)
        self.insert(wall)
        return wall

    def add_mesh(self, mesh, material: str, name: str | None, center=None) -> Wall:
        """A triangle-mesh wall (``TriangleMesh`` or an object with vertices and faces)."""
        verts = np.asarray(mesh.vertices, dtype=float)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        rows = triangle_primitives(verts, faces)
        c = verts.mean(axis=0) if center is None else np.asarray(center, float)
        wall = self.add(name, material, "mesh", [PRIM_TRI] * len(rows), rows, center=c)
        wall.mesh_vertices_ref = verts.copy()
        wall.mesh_faces = faces.copy()
        return wall

    def insert(self, wall: Wall) -> None:
        self.by_name[wall.name] = wall
        self.ordered.append(wall)
        self.dirty = True

    def get(self, name: str) -> Wall:
        if name not in self.by_name:
            raise ValueError(f"unknown wall {name!r}; walls: {list(self.by_name)}")
        return self.by_name[name]

    def remove(self, name: str) -> None:
        wall = self.get(name)
        del self.by_name[name]
        self.ordered.remove(wall)
        self.dirty = True

    def set_motion(self, name: str, motion) -> None:
        """Attach a motion (``plugdem.engine.motion``) to a wall; ``None`` stops it."""
        w = self.get(name)
        w.motion = motion
        w._motion_applied = None  # updated at the start of the next run, then every `every`
        if motion is None:
            w.velocity = np.zeros(3)
            w.angular_velocity = np.zeros(3)
            if self.arrays is not None:
                self.sync_to_arrays()

    # ------------------------------------------------------------------ kernel arrays
    def pack(self, material_index: Callable[[str], int]) -> None:
        """Build the :class:`~plugdem.engine.records.Walls` record of the walls now."""
        walls = self.ordered
        nw = len(walls)
        types, refs, owner, start, feats = [], [], [], [0], []
        n_edges = n_verts = 0
        for k, wall in enumerate(walls):
            f = np.full((len(wall.prim_types), 6), -1, dtype=np.int64)
            if wall.kind == "mesh":
                f = mesh_features(wall.mesh_faces)
                f[:, 0:3] += n_edges
                f[:, 3:6] += n_verts
                n_edges = int(f[:, 0:3].max()) + 1
                n_verts = int(f[:, 3:6].max()) + 1
            feats.append(f)
            types.append(wall.prim_types)
            refs.append(wall.prim_ref)
            owner.append(np.full(len(wall.prim_types), k, dtype=np.int32))
            start.append(start[-1] + len(wall.prim_types))
        prims_ref = np.ascontiguousarray(np.concatenate(refs)) if nw else np.zeros(
            (0, PRIM_WIDTH))
        self.arrays = Walls(
            prim_types=np.concatenate(types).astype(np.int32) if nw else np.zeros(0, np.int32),
            prim_wall=np.concatenate(owner) if nw else np.zeros(0, np.int32),
            prim_feat=np.concatenate(feats) if nw else np.zeros((0, 6), np.int64),
            prims=prims_ref.copy(),
            prims_ref=prims_ref,
            wall_prim_start=np.asarray(start, dtype=np.int64),
            wall_mat=np.array([material_index(w.material) for w in walls], dtype=np.int32),
            wall_center=np.array([w.center for w in walls]).reshape(nw, 3),
            wall_center_ref=np.array([w.center_ref for w in walls]).reshape(nw, 3),
            wall_rot=np.array([w.rotation for w in walls]).reshape(nw, 3, 3),
            wall_vel=np.array([w.velocity for w in walls]).reshape(nw, 3),
            wall_omega=np.array([w.angular_velocity for w in walls]).reshape(nw, 3),
            wall_moving=np.zeros(nw, dtype=np.bool_),
            wall_disp=np.zeros(nw),
            wall_f=np.zeros((nw, 3)),
            wall_t=np.zeros((nw, 3)),
            wall_extent=np.asarray([_extent(w) for w in walls], dtype=float),
        )
        self.sync_to_arrays()
        self.dirty = False

    def sync_to_arrays(self) -> None:
        """Push the Python-side wall poses and velocities into the kernel arrays."""
        W = self.arrays
        for k, w in enumerate(self.ordered):
            W.wall_center[k] = w.center
            W.wall_center_ref[k] = w.center_ref
            W.wall_rot[k] = w.rotation
            W.wall_vel[k] = w.velocity
            W.wall_omega[k] = w.angular_velocity
            W.wall_moving[k] = bool(np.any(w.velocity != 0) or np.any(w.angular_velocity != 0))
            I.update_primitives(W, k)

    def sync_from_arrays(self) -> None:
        """Pull each wall's pose and load (of the last step) from the kernel arrays."""
        W = self.arrays
        for k, w in enumerate(self.ordered):
            w.center = W.wall_center[k].copy()
            w.rotation = W.wall_rot[k].copy()
            w.force = W.wall_f[k].copy()
            w.torque = W.wall_t[k].copy()

    def bound_points(self) -> list[np.ndarray]:
        """Points spanning the bounded walls (rectangle corners, triangle vertices), m."""
        pts = []
        for wall in self.ordered:
            if wall.kind == "plane":
                continue
            g = wall.current_primitives()
            pts.append(g[:, 0:3])
            if wall.kind == "mesh":
                pts.append(g[:, 3:6])
                pts.append(g[:, 6:9])
            else:
                for su in (-1, 1):
                    for sv in (-1, 1):
                        pts.append(g[:, 0:3] + su * g[:, 12:13] * g[:, 6:9]
                                   + sv * g[:, 13:14] * g[:, 9:12])
        return pts

    # ------------------------------------------------------------------ motions, records
    def motion_periods(self) -> list[int]:
        """Update period (steps) of every attached motion: chunks end at their multiples."""
        return [max(1, int(w.motion.every)) for w in self.ordered if w.motion is not None]

    def update_motions(self, sim, step_count: int) -> None:
        """Update the wall motions due at this step count (and none other).

        A motion is updated at every step count that is a multiple of its ``every`` and,
        once, at the first chunk after it was attached (so a motion set between runs acts
        at once). Each update sets the wall's V and Ω for the interval up to the motion's
        next update; profiles are sampled at that interval's middle
        (``Motion._mid_time`` reads its length from ``sim._next_chunk_steps``). Updates
        thus depend on the step count only, never on how the run is cut into chunks by
        ``run()`` calls, callbacks, VTK frames, ``until`` checks or checkpoints; the
        step of each wall's last update is part of the checkpoint.
        """
        changed = False
        for wall in self.ordered:
            motion = wall.motion
            if motion is None:
                continue
            every = max(1, int(motion.every))
            fresh = wall._motion_applied is not motion
            if not fresh and (step_count % every != 0 or wall._motion_step == step_count):
                continue
            self.next_chunk_steps = every - step_count % every
            motion.apply(wall, sim)
            wall._motion_applied = motion
            wall._motion_step = step_count
            changed = True
        if changed:
            self.sync_to_arrays()

    def record(self, time: float) -> None:
        """Add a sample to every wall's history."""
        for wall in self.ordered:
            wall._record(time)

    # ------------------------------------------------------------------ checkpoints
    def saved(self) -> tuple[list[dict], dict[str, np.ndarray]]:
        """Each wall's config and its arrays (``walls/{k}/…``) for ``Simulation.state``
        (the arrays themselves: the caller copies)."""
        configs, arrays = [], {}
        for k, w in enumerate(self.ordered):
            cfg = {"name": w.name, "material": w.material, "kind": w.kind, "motion": None,
                   "history_len": len(w._history["time"]),
                   "motion_applied": w.motion is not None and w._motion_applied is w.motion,
                   "motion_step": w._motion_step}
            for field in ("prim_types", "prim_ref", "center_ref", "center", "rotation",
                          "velocity", "angular_velocity", "force", "torque"):
                arrays[f"walls/{k}/{field}"] = np.asarray(getattr(w, field))
            if w.mesh_faces is not None:
                arrays[f"walls/{k}/mesh_faces"] = w.mesh_faces
                arrays[f"walls/{k}/mesh_vertices_ref"] = w.mesh_vertices_ref
            for hk, hv in w._history.items():
                arrays[f"walls/{k}/history/{hk}"] = np.asarray(hv)
            if w.motion is not None:
                try:
                    arrays[f"walls/{k}/motion"] = np.frombuffer(pickle.dumps(w.motion),
                                                                dtype=np.uint8)
                    cfg["motion"] = "pickle"
                except Exception as exc:  # a lambda in a FunctionMotion, say
                    warnings.warn(f"checkpoint: the motion of wall {w.name!r} cannot be saved "
                                  f"({exc}); re-attach it after loading", stacklevel=4)
            configs.append(cfg)
        return configs, arrays

    def load_saved(self, configs: list[dict], arrays: Mapping[str, np.ndarray]) -> None:
        """Add the walls of :meth:`saved`'s output (read from a checkpoint)."""
        for k, cfg in enumerate(configs):
            g = lambda f, k=k: arrays[f"walls/{k}/{f}"]  # noqa: E731
            w = Wall(cfg["name"], cfg["material"], cfg["kind"], g("prim_types"), g("prim_ref"),
                     g("center_ref"))
            for field in ("center", "rotation", "velocity", "angular_velocity", "force",
                          "torque"):
                setattr(w, field, np.array(g(field)))
            if f"walls/{k}/mesh_faces" in arrays:
                w.mesh_faces = np.array(g("mesh_faces"))
                w.mesh_vertices_ref = np.array(g("mesh_vertices_ref"))
            for hk in w._history:
                arr = arrays[f"walls/{k}/history/{hk}"]
                w._history[hk] = [a.copy() if isinstance(a, np.ndarray) else a for a in arr] \
                    if cfg["history_len"] else []
                if hk in ("time", "rotation_angle"):
                    w._history[hk] = [float(a) for a in arr]
            if cfg["motion"] == "pickle":
                w.motion = pickle.loads(arrays[f"walls/{k}/motion"].tobytes())
                if cfg["motion_applied"]:
                    # already updated for the current interval: next update at its step
                    w._motion_applied = w.motion
                w._motion_step = cfg["motion_step"]
            self.by_name[w.name] = w
            self.ordered.append(w)


def _extent(w: Wall) -> float:
    """How far a wall's primitives reach from its centre (m; 0 for a plane): the lever
    arm that bounds how far a rotation moves them."""
    g = w.prim_ref
    if w.kind == "plane":
        return 0.0
    pts = np.concatenate([g[:, 0:3], g[:, 3:6], g[:, 6:9]]) if w.kind == "mesh" else g[:, 0:3]
    e = float(np.linalg.norm(pts - w.center_ref, axis=1).max())
    if w.kind == "rectangle":
        e += float(np.hypot(g[:, 12], g[:, 13]).max())
    return e
