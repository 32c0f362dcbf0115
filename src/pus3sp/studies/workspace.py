"""The orientation workspace of the 3PUS-S(P), mapped in both configurations.

Parameterisation of the platform's orientation, for a platform turning about S (all angles in rad):

* tilt azimuth psi in [0, 2 pi): the direction, about z_O, towards which the platform normal w leans;
* tilt theta >= 0: the angle between w and z_O;
* torsion tau: the turn of the platform about its own normal w, relative to a pure tilt.

R = Rz(psi) Ry(theta) Rz(-psi) Rz(tau) = Rz(psi) Ry(theta) Rz(tau - psi): the paper's Z-Y-Z angles are
phi1 = psi, phi2 = theta, phi3 = tau - psi, and the torsion is tau = phi1 + phi3 (a pose with phi2 < 0
is the same as psi + pi, -phi2, the same torsion). The slide length d is d0 in configuration 1 and a
chosen set of values between the end stop and d0 in configuration 2.

At every grid point, with the platform at rest (the static problem):

* ``reachable`` (every leg reaches its attachment point) and ``limiting_leg`` (0 if reachable, else the
  first leg i = 1..3 that cannot), ``reach_margin_m`` = min over the legs of l1 - |horizontal B_i A_i|;
* ``singularity``: the platform wrench matrix's determinant normalised by the product of its column
  norms, in [-1, 1]; its zero set is the parallel-singular surface (it changes sign through it);
* ``cond``: the wrench matrix's 1-norm condition number (:mod:`pus3sp.dynamics.wrench`);
* ``Fd_static_N`` (3): the driving forces holding the pose under gravity (and an optional payload at Q);
* ``Fw_static_N``: the middle leg's force along w (configuration 1: the locking force; 2: the spring);
* ``lock_margin_N`` = F_pre - Fw (configuration 1; negative: the slide would unlock; NaN in configuration 2);
* ``F_ext_static_N``: the external force along w at Q that holds the slide at d (configuration 2; 0 in 1).

Points that are unreachable or exactly singular carry NaN forces. The map is computed by the batched
equations of :mod:`pus3sp.dynamics.batched` in chunks (bounded memory); :func:`evaluate_poses` gives the
same fields at any poses (the consistency with the inverse dynamics is tested).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pus3sp.dynamics.kinematics import LegKinematics, PlatformKinematics
from pus3sp.dynamics.wrench import wrench_condition, wrench_matrix
from pus3sp.errors import InputError
from pus3sp.model.geometry import base_points, platform_points
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.euler import rotation_zyz
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

CHUNK_POINTS = 50_000
FIELDS: dict[str, tuple[str, str]] = {
    "reachable": ("-", "every leg reaches its attachment point (bool)"),
    "limiting_leg": ("-", "0 if reachable, else the first leg (1..3) that cannot reach (int8)"),
    "reach_margin_m": ("m", "min over the legs of l1 - horizontal distance B_i A_i (< 0: unreachable)"),
    "singularity": (
        "-",
        "det(W) / prod |W columns| of the platform wrench matrix; zero on the parallel-singular "
        "surface, changes sign through it; NaN where unreachable",
    ),
    "cond": ("-", "1-norm condition number of the platform wrench matrix (inf where exactly singular)"),
    "Fd_static_N": ("N", "driving forces Fd1..Fd3 (last axis) holding the pose at rest, actuator on slider along +z_O"),
    "Fw_static_N": ("N", "middle leg's force on the platform along +w (configuration 1: locking force; 2: spring)"),
    "lock_margin_N": ("N", "F_pre - Fw_static in configuration 1 (< 0: the slide would unlock); NaN in 2"),
    "F_ext_static_N": ("N", "external force along w at Q holding the slide at d (configuration 2; 0 in 1)"),
}


@dataclass(frozen=True)
class WorkspaceGrid:
    """The grid: azimuth (n_az,), tilt (n_tilt,), torsion (n_tor,) [rad]; slide lengths d (n_d,) [m] with their
    configuration (1 for the locked d0, 2 otherwise); payload [kg] at Q."""

    azimuth_rad: np.ndarray
    tilt_rad: np.ndarray
    torsion_rad: np.ndarray
    d_m: np.ndarray
    config: np.ndarray
    payload_kg: float = 0.0

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return (self.d_m.size, self.azimuth_rad.size, self.tilt_rad.size, self.torsion_rad.size)

    @classmethod
    def regular(
        cls,
        mech: Mechanism,
        resolution: int = 32,
        *,
        tilt_max: float = 0.6,
        torsion_max: float = 0.6,
        n_d: int = 3,
        payload_kg: float = 0.0,
    ) -> WorkspaceGrid:
        """A regular grid of ``resolution`` points per angle: azimuth over [0, 2 pi), tilt over [0, tilt_max],
        torsion over [-torsion_max, torsion_max]; d0 (configuration 1) and ``n_d`` slide lengths of
        configuration 2 from d0 down to the end stop."""
        if resolution < 2:
            raise InputError(f"--resolution {resolution}: at least 2 points per axis are needed")
        if not (0 < tilt_max < np.pi / 2) or not (0 < torsion_max <= np.pi):
            raise InputError(f"tilt_max = {tilt_max} must be in (0, pi/2) and torsion_max = {torsion_max} in (0, pi]")
        if n_d < 0:
            raise InputError(f"n_d = {n_d} must be >= 0")
        if payload_kg < 0 or not np.isfinite(payload_kg):
            raise InputError(f"payload = {payload_kg} kg must be a finite mass >= 0")
        law = mech.slide_law
        d2 = np.linspace(law.d0, law.d_end_stop, n_d) if n_d else np.zeros(0)
        return cls(
            np.linspace(0.0, 2 * np.pi, resolution, endpoint=False),
            np.linspace(0.0, tilt_max, resolution),
            np.linspace(-torsion_max, torsion_max, resolution),
            np.concatenate([[law.d0], d2]),
            np.concatenate([[1], np.full(d2.size, 2)]).astype(int),
            float(payload_kg),
        )


def orientation_angles(R: np.ndarray) -> np.ndarray:
    """(azimuth, tilt, torsion) of rotations R (N, 3, 3), shape (N, 3) [rad]; azimuth in [0, 2 pi)
    (0 where the tilt is 0), torsion in (-pi, pi]."""
    w = R[:, :, 2]
    tilt = np.arccos(np.clip(w[:, 2], -1.0, 1.0))
    azimuth = np.where(tilt > 1e-12, np.mod(np.arctan2(w[:, 1], w[:, 0]), 2 * np.pi), 0.0)
    tilted = rotation_zyz(np.stack([azimuth, tilt, -azimuth], axis=1))
    M = np.einsum("nji,njk->nik", tilted, R)  # Rz(torsion)
    return np.stack([azimuth, tilt, np.arctan2(M[:, 1, 0], M[:, 0, 0])], axis=1)


def evaluate_poses(
    mech: Mechanism,
    azimuth: np.ndarray,
    tilt: np.ndarray,
    torsion: np.ndarray,
    d: np.ndarray,
    config: np.ndarray,
    payload_kg: float = 0.0,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> dict[str, np.ndarray]:
    """The map's fields (module docstring) at N poses given as flat arrays (N,) [rad, rad, rad, m, 1|2]."""
    p = mech.params
    n = azimuth.size
    R = rotation_zyz(np.stack([azimuth, tilt, torsion - azimuth], axis=1))
    w = R[:, :, 2]
    Q = np.array([0.0, 0.0, p.l0]) + d[:, None] * w
    r = np.einsum("nij,kj->nki", R, platform_points(p))
    A = Q[:, None, :] + r
    B = base_points(p)
    k = A - B[None]
    horizontal = np.hypot(k[..., 0], k[..., 1])
    margin_legs = p.l1 - horizontal
    reachable = np.all(margin_legs > 0.0, axis=1)
    limiting = np.where(reachable, 0, np.argmax(margin_legs <= 0.0, axis=1) + 1).astype(np.int8)
    h = np.sqrt(np.maximum(p.l1**2 - horizontal**2, 0.0))
    slider = k[..., 2] - h
    U = B[None] + slider[..., None] * np.array([0.0, 0.0, 1.0])
    e = (A - U) / p.l1
    zeros3 = np.zeros((n, 3))
    pk = PlatformKinematics(R, zeros3, zeros3, Q, zeros3, zeros3)
    legs = LegKinematics(slider, zeros3, zeros3, A, U, e, np.zeros_like(A), np.zeros_like(A))
    W = wrench_matrix(p, pk, legs)
    cond = wrench_condition(W)
    scale = np.prod(np.linalg.norm(W, axis=1), axis=1)
    singularity = np.where(reachable, np.linalg.det(W) / scale, np.nan)
    mass = p.m + payload_kg
    b = np.zeros((n, 6))
    b[:, 2] = mass * p.g
    cfg2 = config == 2
    F_spring = np.asarray(mech.slide_law.spring_force(d), dtype=float)
    b[cfg2, :3] -= F_spring[cfg2, None] * w[cfg2]
    ok = reachable & (cond < tol.singular_cond)
    x = np.full((n, 6), np.nan)
    if ok.any():
        x[ok] = np.linalg.solve(W[ok], b[ok][..., None])[..., 0]
    Fd = p.m_d * p.g + x[:, :3] * e[..., 2]
    Fw = np.where(cfg2, np.where(ok, F_spring, np.nan), x[:, 5])
    return {
        "reachable": reachable,
        "limiting_leg": limiting,
        "reach_margin_m": np.min(margin_legs, axis=1),
        "singularity": singularity,
        "cond": np.where(reachable, cond, np.nan),
        "Fd_static_N": Fd,
        "Fw_static_N": Fw,
        "lock_margin_N": np.where(cfg2, np.nan, p.F_pre - Fw),
        "F_ext_static_N": np.where(cfg2, x[:, 5], np.where(ok, 0.0, np.nan)),
    }


@dataclass(frozen=True)
class WorkspaceMap:
    """The fields of :data:`FIELDS` on a :class:`WorkspaceGrid`, each of shape grid.shape (+ (3,) for Fd)."""

    grid: WorkspaceGrid
    fields: dict[str, np.ndarray] = field(repr=False)

    def summary(self) -> dict[str, Any]:
        f, g = self.fields, self.grid
        out: dict[str, Any] = {"points": int(np.prod(g.shape)), "slices": []}
        for j, (d, cfg) in enumerate(zip(g.d_m, g.config)):
            reach = f["reachable"][j]
            entry = {
                "d_m": float(d),
                "config": int(cfg),
                "reachable_fraction": float(reach.mean()),
                "cond_median": float(np.nanmedian(f["cond"][j])) if reach.any() else None,
            }
            if cfg == 1 and reach.any():
                lm = f["lock_margin_N"][j]
                entry["lock_margin_min_N"] = float(np.nanmin(lm)) if np.isfinite(lm).any() else None
                entry["unlocking_fraction"] = float(np.mean(lm[reach & np.isfinite(lm)] < 0))
            out["slices"].append(entry)
        return out


def workspace_map(
    mech: Mechanism, grid: WorkspaceGrid, tol: Tolerances = DEFAULT_TOLERANCES, chunk: int = CHUNK_POINTS
) -> WorkspaceMap:
    """Evaluate the map on the grid, ``chunk`` points at a time (memory bounded by the chunk and the result)."""
    from pus3sp.resources import require_memory

    shape = grid.shape
    total = int(np.prod(shape))
    require_memory(total, 120, f"a workspace map of {total:.3g} points", "use a smaller --resolution")
    out = {
        name: np.empty(
            shape + ((3,) if name == "Fd_static_N" else ()),
            dtype=bool if name == "reachable" else np.int8 if name == "limiting_leg" else float,
        )
        for name in FIELDS
    }
    D, AZ, TI, TO = np.meshgrid(
        np.arange(shape[0]), grid.azimuth_rad, grid.tilt_rad, grid.torsion_rad, indexing="ij", sparse=True
    )
    flat = {name: v.reshape(total, *v.shape[len(shape) :]) for name, v in out.items()}
    idx = np.arange(total)
    for start in range(0, total, chunk):
        k = idx[start : start + chunk]
        dj, a, ti, to = np.unravel_index(k, shape)
        values = evaluate_poses(
            mech,
            grid.azimuth_rad[a],
            grid.tilt_rad[ti],
            grid.torsion_rad[to],
            grid.d_m[dj],
            grid.config[dj],
            grid.payload_kg,
            tol,
        )
        for name, v in values.items():
            flat[name][k] = v
    del D, AZ, TI, TO
    return WorkspaceMap(grid, out)


def npz_bytes(ws: WorkspaceMap) -> bytes:
    """The map as an ``.npz`` archive (numpy's zip of arrays): the axes and every field (see :func:`schema`)."""
    import io

    buf = io.BytesIO()
    g = ws.grid
    arrays: dict[str, Any] = {
        "azimuth_rad": g.azimuth_rad,
        "tilt_rad": g.tilt_rad,
        "torsion_rad": g.torsion_rad,
        "d_m": g.d_m,
        "config": g.config,
        **ws.fields,
    }
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def schema(ws: WorkspaceMap) -> dict[str, Any]:
    """The self-description of the ``.npz`` file: axes (name, unit, size), fields (shape, unit, meaning)."""
    g = ws.grid
    axes = {
        "d_m": ("m", "slide length |SQ| of the slice (axis 0)"),
        "azimuth_rad": ("rad", "tilt azimuth psi (axis 1)"),
        "tilt_rad": ("rad", "tilt theta (axis 2)"),
        "torsion_rad": ("rad", "torsion tau about w (axis 3)"),
        "config": ("-", "configuration of each d slice: 1 locked at d0, 2 slide free (same length as d_m)"),
    }
    return {
        "format": "numpy .npz (read with numpy.load); R = Rz(azimuth) Ry(tilt) Rz(torsion - azimuth), "
        "i.e. Z-Y-Z phi1 = azimuth, phi2 = tilt, phi3 = torsion - azimuth",
        "axes": {
            name: {"unit": u, "meaning": m, "size": int(np.size(getattr(g, name)))} for name, (u, m) in axes.items()
        },
        "fields": {
            name: {"unit": u, "meaning": m, "shape": list(ws.fields[name].shape), "dtype": str(ws.fields[name].dtype)}
            for name, (u, m) in FIELDS.items()
        },
        "payload_kg": g.payload_kg,
    }


def schema_json(ws: WorkspaceMap) -> str:
    return json.dumps(schema(ws), indent=2) + "\n"
