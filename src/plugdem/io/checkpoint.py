"""Checkpoints: the whole simulation in one file, restartable bit for bit.

A checkpoint is a NumPy ``.npz`` archive holding the configuration (JSON), every particle
array, the neighbour lists with their contact and bond history, each wall's pose,
motion and recorded history, and the simulation's random state. It is written to a
temporary name in the same folder and then renamed (``os.replace``), so a process killed
mid-write never leaves a half-written checkpoint under the final name.

A run of 2N steps and a run of N steps + save + load + N steps end with identical arrays.
"""

from __future__ import annotations

import json
import os
import pickle
import warnings
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1

_SIM_SCALARS = ("_dt_user", "_dt", "_skin_user", "max_speed", "threads", "on_escape",
                "wall_record_every", "failure_dir", "step_count", "_time0", "rebuild_count",
                "_prepared", "_lists_valid", "_walls_dirty", "local_damping",
                "domain_growths", "max_domain_growth")


def _array_or_none(a):
    return None if a is None else np.asarray(a)


def save_checkpoint(sim, path: str | os.PathLike) -> Path:
    """Write ``sim`` to ``path`` (``.npz``) atomically; returns the path."""
    import plugdem

    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    config = {
        "format": FORMAT_VERSION,
        "plugdem_version": plugdem.__version__,
        "materials": [m.model_dump() for m in sim.materials],
        "interactions": [[a, b, i.model_dump()] for (a, b), i in sim.interactions.items()],
        "options": sim.options.model_dump(),
        "gravity": sim.gravity.tolist(),
        "domain_user": None if sim._domain_user is None else [v.tolist() for v in
                                                              sim._domain_user],
        "scalars": {k: getattr(sim, k) for k in _SIM_SCALARS},
        "removed_ids": list(map(int, sim.removed_ids)),
        "next_id": int(sim._state.next_id),
        "walls": [],
        "has_x_ref": hasattr(sim, "_x_ref"),
        "has_map": sim._map_to_list is not None,
        "skin": getattr(sim, "_skin", None),
        "lo": getattr(sim, "_lo", np.zeros(3)).tolist() if hasattr(sim, "_lo") else None,
        "hi": getattr(sim, "_hi", np.zeros(3)).tolist() if hasattr(sim, "_hi") else None,
        "domain0": None if getattr(sim, "_domain0", None) is None else sim._domain0.tolist(),
        "bonds": sim._bonds.config(),
        "bond_specs": [[a, b, sp.model_dump()] for (a, b), sp in sim.bond_specs.items()],
        "bond_time": sim._bond_time,
        "bond_pairs": sim._bond_pairs,
        "bond_every": sim._bond_every,
        "bond_until": sim._bond_until,
    }
    for name, arr in sim._state.arrays().items():
        arrays[f"particles/{name}"] = arr
    for name, arr in sim._lists.items():
        arrays[f"lists/{name}"] = arr
    if hasattr(sim, "_x_ref"):
        arrays["x_ref"] = sim._x_ref
    if sim._map_to_list is not None:
        arrays["map_to_list"] = sim._map_to_list
    for k, w in enumerate(sim._wall_list):
        cfg = {"name": w.name, "material": w.material, "kind": w.kind, "motion": None,
               "history_len": len(w._history["time"]),
               "motion_applied": w.motion is not None and w._motion_applied is w.motion,
               "motion_step": w._motion_step}
        for field in ("prim_types", "prim_ref", "center_ref", "center", "rotation", "velocity",
                      "angular_velocity", "force", "torque"):
            arrays[f"walls/{k}/{field}"] = np.asarray(getattr(w, field))
        if w.mesh_faces is not None:
            arrays[f"walls/{k}/mesh_faces"] = w.mesh_faces
            arrays[f"walls/{k}/mesh_vertices_ref"] = w.mesh_vertices_ref
        for hk, hv in w._history.items():
            arrays[f"walls/{k}/history/{hk}"] = np.asarray(hv)
        if w.motion is not None:
            try:
                arrays[f"walls/{k}/motion"] = np.frombuffer(pickle.dumps(w.motion), dtype=np.uint8)
                cfg["motion"] = "pickle"
            except Exception as exc:  # a lambda in a FunctionMotion, say
                warnings.warn(f"checkpoint: the motion of wall {w.name!r} cannot be saved "
                              f"({exc}); re-attach it after loading", stacklevel=2)
        config["walls"].append(cfg)
    for name, arr in sim._bonds.arrays().items():
        arrays[f"bonds/{name}"] = arr
    if getattr(sim, "rng", None) is not None:
        config["rng_state"] = sim.rng.bit_generator.state
    arrays["config"] = np.array(json.dumps(config, default=_json_default))
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def load_checkpoint(path: str | os.PathLike):
    """Rebuild the Simulation saved in ``path``."""
    from plugdem.engine.simulation import Simulation
    from plugdem.engine.walls import Wall
    from plugdem.materials import BondSpec, ContactOptions, Interaction, Material

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    try:
        z = np.load(path, allow_pickle=False)
        config = json.loads(str(z["config"]))
    except Exception as exc:
        raise ValueError(f"checkpoint {path} is not a readable plugdem checkpoint: {exc}") from None
    if config.get("format") != FORMAT_VERSION:
        raise ValueError(f"checkpoint {path}: format {config.get('format')} is not supported "
                         f"(this plugdem reads format {FORMAT_VERSION})")
    materials = [Material(**m) for m in config["materials"]]
    interactions = {(a, b): Interaction(**i) for a, b, i in config["interactions"]}
    dom = config["domain_user"]
    specs = {(a, b): BondSpec(**sp) for a, b, sp in config.get("bond_specs", [])}
    sim = Simulation(materials, interactions, gravity=config["gravity"], bonds=specs,
                     options=ContactOptions(**config["options"]),
                     domain=None if dom is None else (np.array(dom[0]), np.array(dom[1])))
    for k, v in config["scalars"].items():
        setattr(sim, k, v)
    sim.removed_ids = list(config["removed_ids"])
    files = set(z.files)
    pdata = {k.split("/", 1)[1]: z[k] for k in files if k.startswith("particles/")}
    sim._state.load_arrays(pdata, config["next_id"])
    sim._lists = {k.split("/", 1)[1]: z[k] for k in files if k.startswith("lists/")}
    if "wprim" in sim._lists and "wdist0" not in sim._lists:
        # written before wall slots kept their rebuild distance: 0 disables the shortcut
        sim._lists["wdist0"] = np.zeros(len(sim._lists["wprim"]))
    if config["has_x_ref"]:
        sim._x_ref = z["x_ref"]
    sim._map_to_list = z["map_to_list"] if config["has_map"] else None
    if config["skin"] is not None:
        sim._skin = config["skin"]
    if config["lo"] is not None:
        sim._lo, sim._hi = np.array(config["lo"]), np.array(config["hi"])
        if dom is None:  # the default domain; older files: it has not grown yet
            d0 = config.get("domain0")
            sim._domain0 = np.array(d0) if d0 is not None else sim._hi - sim._lo
    for k, cfg in enumerate(config["walls"]):
        g = lambda f, k=k: z[f"walls/{k}/{f}"]
        w = Wall(cfg["name"], cfg["material"], cfg["kind"], g("prim_types"), g("prim_ref"),
                 g("center_ref"))
        for field in ("center", "rotation", "velocity", "angular_velocity", "force", "torque"):
            setattr(w, field, np.array(g(field)))
        if f"walls/{k}/mesh_faces" in files:
            w.mesh_faces = np.array(g("mesh_faces"))
            w.mesh_vertices_ref = np.array(g("mesh_vertices_ref"))
        for hk in w._history:
            arr = z[f"walls/{k}/history/{hk}"]
            w._history[hk] = [a.copy() if isinstance(a, np.ndarray) else a for a in arr] \
                if cfg["history_len"] else []
            if hk in ("time", "rotation_angle"):
                w._history[hk] = [float(a) for a in arr]
        if cfg["motion"] == "pickle":
            w.motion = pickle.loads(z[f"walls/{k}/motion"].tobytes())
            if cfg.get("motion_applied"):
                # already updated for the current interval: next update at its step
                w._motion_applied = w.motion
            w._motion_step = cfg.get("motion_step")
        sim.walls[w.name] = w
        sim._wall_list.append(w)
    from plugdem.engine.bonds import BondSet

    barrays = {k.split("/", 1)[1]: z[k] for k in files if k.startswith("bonds/")}
    sim._bonds = BondSet.from_saved(config["bonds"], barrays)
    if "pair_bond" not in barrays and "nbr" in sim._lists:
        # written before bonds were evaluated with their list pairs: no pair is bonded
        # in the saved list; bonds, if any, are indexed afresh at a rebuild before the
        # next step (the contact history is carried over)
        sim._bonds.pair_bond = np.full(len(sim._lists["nbr"]), -1, dtype=np.int32)
        if len(sim._bonds):
            sim._lists_valid = False
    sim._bond_time = config.get("bond_time")
    pairs = config.get("bond_pairs")
    sim._bond_pairs = None if pairs is None else [tuple(p) for p in pairs]
    sim._bond_every = config.get("bond_every")
    sim._bond_until = config.get("bond_until")
    if "rng_state" in config:
        sim.rng = np.random.default_rng()
        sim.rng.bit_generator.state = config["rng_state"]
    nb = (len(sim._state) + 63) // 64
    sim._blocks = (np.zeros(nb), np.zeros(nb, dtype=np.int64), np.zeros(nb, dtype=np.int64))
    sim._id_order_cache = None
    z.close()
    return sim
