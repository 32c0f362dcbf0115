"""Known external loads on a closed chain's links, as Pinocchio's per-joint external forces.

A :class:`LinkLoad` is a force at a point of a link and a torque, in world or link axes, constant or from a
table in time (:func:`read_loads` reads them from a TOML file).
An :class:`ExternalWrench` acts on the body that carries a named frame: a force [N] and a moment [N m]
about the frame's origin, both in {world} axes. RNEA takes external forces per joint in the joint's
local frame, about the joint's origin: for a frame placed at t_f in its parent joint j (world rotation
R_j), f_j = R_j^T f and n_j = t_f x f_j + R_j^T m, independent of the joint's world position.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.numbers import not_a_number, toml_underscored_numbers
from pus3sp.errors import InputError, ModelError


@dataclass(frozen=True)
class ExternalWrench:
    """A wrench applied to the body carrying a frame: force [N] and moment [N m] about the frame's
    origin, both in {world} axes."""

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class LinkLoad:
    """A known load on a link: a force [N] applied at a point of the link and a torque [N m].

    Attributes:
        link: the link (any frame of the model: its body carries the load).
        point: where the force acts, in the link's frame [m] (default its origin).
        force, torque: (3,) in ``axes``; constant, unless ``table`` is given.
        axes: ``"world"``: {world} axes; ``"link"``: the link's own axes (the load turns with it).
        table: a load that varies in time: sample times (M,) [s] and the wrench there (M, 6)
            [fx, fy, fz [N], mx, my, mz [N m]] in ``axes``, interpolated linearly (held beyond its ends).
    """

    link: str
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axes: str = "world"
    table: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class FrameLoad:
    """A load resolved onto its link's parent joint: the joint id, the point t (3,) [m] and the link's rotation
    Rf (3, 3) in the joint's frame, and the load itself."""

    joint: int
    t: np.ndarray
    Rf: np.ndarray
    load: LinkLoad

    def wrench(self, times: np.ndarray) -> np.ndarray:
        """The load's [force; torque] (N, 6) at the times (N,), in its own axes."""
        if self.load.table is None:
            return np.tile(np.concatenate([self.load.force, self.load.torque]), (times.size, 1))
        tt, W = self.load.table
        return np.stack([np.interp(times, tt, W[:, i]) for i in range(6)], axis=1)


def frame_loads(
    chain: ClosedChain, wrenches: Mapping[str, ExternalWrench] | Sequence[LinkLoad] | None
) -> tuple[FrameLoad, ...]:
    """The loads (:class:`LinkLoad`, or wrenches on named frames), each resolved onto its link's parent joint.

    Raises:
        ModelError: a link (frame) the model does not have, a force, torque or point that is not three finite
            numbers, axes other than world or link.
    """
    model = chain.model
    if isinstance(wrenches, Mapping):
        loads = [LinkLoad(name, force=w.force, torque=w.moment) for name, w in wrenches.items()]
    else:
        loads = list(wrenches or ())
    out = []
    for load in loads:
        if not model.existFrame(load.link):
            raise ModelError(f"a load on {load.link!r}, which is no link (frame) of the model")
        for what in ("point", "force", "torque"):
            value = np.asarray(getattr(load, what), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ModelError(
                    f"the load on {load.link!r}: {what} must be three finite numbers, not {getattr(load, what)!r}"
                )
        if load.axes not in ("world", "link"):
            raise ModelError(f"the load on {load.link!r}: frame {load.axes!r} is not 'world' or 'link'")
        frame = model.frames[model.getFrameId(load.link)]
        t = np.asarray(frame.placement.act(np.asarray(load.point, dtype=float)))
        out.append(FrameLoad(int(frame.parentJoint), t, np.array(frame.placement.rotation), load))
    return tuple(out)


def joint_external_forces(
    njoints: int, loads: tuple[FrameLoad, ...], rotations: Mapping[int, np.ndarray], times: np.ndarray | None = None
) -> np.ndarray:
    """Per sample and joint, the external wrench [force; moment] in the joint's local frame about its origin,
    (N, njoints, 6), from the loads, the world rotations (N, 3, 3) of their joints and the sample times (N,)."""
    N = next(iter(rotations.values())).shape[0] if rotations else 1
    times = np.zeros(N) if times is None else np.asarray(times, dtype=float)
    F = np.zeros((N, njoints, 6))
    for load in loads:
        W = load.wrench(times)
        if load.load.axes == "world":
            Rt = np.swapaxes(rotations[load.joint], 1, 2)
            f_local, m_local = np.einsum("nij,nj->ni", Rt, W[:, :3]), np.einsum("nij,nj->ni", Rt, W[:, 3:])
        else:
            f_local, m_local = W[:, :3] @ load.Rf.T, W[:, 3:] @ load.Rf.T
        F[:, load.joint, :3] += f_local
        F[:, load.joint, 3:] += np.cross(load.t, f_local) + m_local
    return F


def pinocchio_forces(F: np.ndarray) -> list[pin.StdVec_Force]:
    """Pinocchio's external-force vectors, one per sample, from F (N, njoints, 6) [force; moment]."""
    out = []
    for Fn in F:
        fext = pin.StdVec_Force()
        for row in Fn:
            fext.append(pin.Force(row[:3], row[3:]))
        out.append(fext)
    return out


def read_loads(path: str | Path) -> tuple[LinkLoad, ...]:
    """The loads of a TOML file: one ``[[load]]`` table per load, with ``link``, optional ``point`` (in the
    link's frame [m]), ``force`` [N] and/or ``torque`` [N m], ``frame`` = ``"world"`` (default) or ``"link"``
    for their axes, and optionally ``table`` = a CSV with ``t_s`` and ``fx_N, fy_N, fz_N, mx_Nm, my_Nm, mz_Nm``
    columns for a load that varies in time (relative to the TOML file's folder).

    Raises:
        InputError: the file cannot be read or parsed, an unknown key (naming the valid ones), a value of the
            wrong kind, each naming the file and the load's number.
    """
    import tomllib

    from pus3sp.closedchain.motion import read_motion_table

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the loads file {str(path)!r}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{str(path)!r} is not valid TOML: {exc}") from None
    for line, number in toml_underscored_numbers(text)[:1]:
        raise InputError(f"{str(path)!r}, line {line}: {not_a_number(number)}")
    unknown = sorted(set(data) - {"load"})
    if unknown or not isinstance(data.get("load", []), list):
        raise InputError(f"{str(path)!r}: expected [[load]] tables only, found {unknown or ['load']}")
    keys = ("link", "point", "force", "torque", "frame", "table")
    out = []
    for k, entry in enumerate(data.get("load", []), start=1):
        where = f"{str(path)!r}, [[load]] number {k}"
        extra = sorted(set(entry) - set(keys))
        if extra:
            raise InputError(f"{where}: unknown key(s) {extra}; valid: {list(keys)}")
        if not isinstance(entry.get("link"), str):
            raise InputError(f'{where}: link = "<link name>" is required')
        vectors: dict[str, tuple[float, float, float]] = {}
        for key in ("point", "force", "torque"):
            value = entry.get(key, [0.0, 0.0, 0.0])
            if not (
                isinstance(value, list)
                and len(value) == 3
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
            ):
                raise InputError(f"{where}: {key} = {value!r}: expected three finite numbers")
            vectors[key] = (float(value[0]), float(value[1]), float(value[2]))
        frame = entry.get("frame", "world")
        if frame not in ("world", "link"):
            raise InputError(f'{where}: frame = {frame!r}: expected "world" or "link"')
        table = None
        if "table" in entry:
            if "force" in entry or "torque" in entry:
                raise InputError(f"{where}: give force/torque or a table, not both")
            columns = ["fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm"]
            t, cols = read_motion_table(path.parent / str(entry["table"]), columns)
            table = (t, np.column_stack([cols[c] for c in columns]))
        out.append(LinkLoad(entry["link"], vectors["point"], vectors["force"], vectors["torque"], frame, table))
    return tuple(out)
