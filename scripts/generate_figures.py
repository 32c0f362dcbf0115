"""Regenerate the figures committed in docs/figures from the package's own commands, with their manifest.

    PYTHONPATH=src python scripts/generate_figures.py           # rewrite docs/figures/*.png and manifest.json
    PYTHONPATH=src python scripts/generate_figures.py --check   # exit 1 naming every stale figure

Every figure is one file a command writes (:data:`FIGURES`: the command line, the file, the data it draws).
A PNG's bits depend on the machine's fonts and libraries, so the manifest (``docs/figures/manifest.json``)
records instead, for each figure: the command, the SHA-256 of the input files it reads, the SHA-256 of the
committed PNG, and a fingerprint of the data drawn: for each drawn quantity (read from the files the
command wrote beside the figure: the table's columns of the figure's configuration over its regular
samples, the workspace map's fields of its slice, the motion and its parallel instants), the count of
values, of NaNs, and their min, max, mean and root mean square. ``--check`` (and tests/test_docs_figures.py)
runs the commands again and calls a figure stale when an input file changed, when its PNG is not the
manifest's, when a figure is missing from either, or when a fingerprint moved by more than
``RTOL * scale + ATOL``. The values compared are sums over samples whose condition number is below
Tolerances.band_cond (3e3) or clipped as the figure clips them, so that another machine's rounding moves
them by about 3e3 * 1e-16 relative: RTOL = 1e-6 leaves a margin of more than 1e3 and still sees any change of
a parameter, a motion or a formula.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIGURES_DIR = ROOT / "docs" / "figures"
MANIFEST = FIGURES_DIR / "manifest.json"
RTOL, ATOL = 1e-6, 1e-9
EXAMPLE_MOTION = "docs/examples/tilt_and_turn.csv"
TWISTED = "docs/twisted_design.toml"
CASSIE_MOTION = "docs/examples/cassie_squat.csv"
#: Cassie's SDF as example-robot-data ships it (the test extra): resolved when the command runs
CASSIE = "cassie_v2.sdf"
CASSIE_JOINTS = ",".join(
    [f"{s}-{j}" for s in ("left", "right") for j in ("roll-op", "yaw-op", "pitch-op", "knee-op", "foot-op")]
    + ["left-knee-shin-joint", "right-knee-shin-joint"]
)

#: run name -> (command line after ``pus3sp``, with OUT for the output folder; input files it reads)
RUNS: dict[str, tuple[list[str], list[str]]] = {
    "case_study": (["case-study", "--out", "OUT"], []),
    "example_file": (["inverse-dynamics", "--motion", EXAMPLE_MOTION, "--out", "OUT"], [EXAMPLE_MOTION]),
    "workspace": (["workspace", "--out", "OUT"], []),
    "workspace_twisted": (["workspace", "--config", TWISTED, "--out", "OUT"], [TWISTED]),
    "cassie": (
        [
            *("closed-chain", "--model", CASSIE, "--motion", CASSIE_MOTION),
            *("--actuated", CASSIE_JOINTS, "--no-passive", "--out", "OUT"),
        ],
        [CASSIE_MOTION],
    ),
}


def cassie_sdf() -> str:
    """The path of example-robot-data's cassie_v2.sdf (the test extra installs it under cmeel.prefix)."""
    import importlib.util
    import site

    relative = Path("cmeel.prefix/share/example-robot-data/robots/cassie_description/robots/cassie_v2.sdf")
    roots = set(site.getsitepackages())
    spec = importlib.util.find_spec("cmeel")
    if spec is not None and spec.submodule_search_locations:
        roots |= {str(Path(p).parent) for p in spec.submodule_search_locations}
    for root in sorted(roots):
        if (Path(root) / relative).is_file():
            return str(Path(root) / relative)
    raise SystemExit("example-robot-data is not installed (pip install -e '.[test]'): Cassie's figure needs it")


def _table(out: Path, name: str) -> dict[str, list[str]]:
    """A CSV table's cells by column."""
    with open(out / name, encoding="utf-8", newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = list(reader)
    return {h: [r[i] for r in rows] for i, h in enumerate(header)}


def _floats(cells: list[str]) -> np.ndarray:
    return np.array([float(c) if c else np.nan for c in cells])


def _forces(table: str, config: int, columns: tuple[str, ...]) -> Callable[[Path], dict[str, np.ndarray]]:
    """The columns a case-study figure draws, over its configuration's regular samples (the figure masks the
    flagged bands)."""

    def drawn(out: Path) -> dict[str, np.ndarray]:
        cols = _table(out, table)
        use = (_floats(cols["config"]) == config) & (np.array(cols["singular"]) == "")
        return {c: _floats(cols[c])[use] for c in ("t_s", *columns)}

    return drawn


def _motion(out: Path, config: int) -> dict[str, np.ndarray]:
    """The motion's path drawn over a workspace map and its parallel instants (from summary.json)."""
    crossings = json.loads((out / "summary.json").read_text(encoding="utf-8"))["motion"]["parallel_crossings"]
    mine = [c for c in crossings if c["config"] == config]
    return {
        "instants_tilt_rad": np.array([c["tilt_rad"] for c in mine]),
        "instants_torsion_rad": np.array([c["torsion_rad"] for c in mine]),
    }


def _singular_map(slice_index: int) -> Callable[[Path], dict[str, np.ndarray]]:
    def drawn(out: Path) -> dict[str, np.ndarray]:
        with np.load(out / "workspace.npz") as z:
            cond, s, reach = z["cond"][slice_index], z["singularity"][slice_index], z["reachable"][slice_index]
            config = int(z["config"][slice_index])
            axes = {k: z[k] for k in ("azimuth_rad", "tilt_rad", "torsion_rad")}
        return {
            **axes,
            "log10_cond_drawn": np.where(reach, np.log10(np.clip(cond, 1.0, 1e6)), np.nan),
            "singularity": s,
            "reachable": reach.astype(float),
            **_motion(out, config),
        }

    return drawn


def _lock_map(out: Path) -> dict[str, np.ndarray]:
    with np.load(out / "workspace.npz") as z:
        j = int(np.flatnonzero(z["config"] == 1)[0])
        lm = z["lock_margin_N"][j]
    finite = lm[np.isfinite(lm)]
    lim = float(np.percentile(np.abs(finite), 95)) if finite.size else 1.0  # the figure's colour limits
    return {"lock_margin_N_drawn": np.clip(lm, -lim, lim), "colour_limit_N": np.array([lim]), **_motion(out, 1)}


def _chain_forces(out: Path) -> dict[str, np.ndarray]:
    """The actuator forces a closed-chain figure draws, over the samples that carry them."""
    cols = _table(out, "inverse_dynamics.csv")
    use = np.array(cols["singular"]) == ""
    return {c: _floats(cols[c])[use] for c in cols if c == "t_s" or c.startswith("tau_")}


FD, F4, EXT = ("Fd1_N", "Fd2_N", "Fd3_N"), ("Fu_N_Q", "Fv_N_Q", "Fw_N_Q"), ("F_ext_N", "F_spring_N")
#: docs/figures name -> (run, the file the run writes, the data the figure draws)
FIGURES: dict[str, tuple[str, str, Callable[[Path], dict[str, np.ndarray]]]] = {
    "fig3_driving_forces_config1.png": (
        "case_study",
        "fig3_driving_forces_config1.png",
        _forces("case_study.csv", 1, FD),
    ),
    "fig4_driving_forces_config2.png": (
        "case_study",
        "fig4_driving_forces_config2.png",
        _forces("case_study.csv", 2, FD),
    ),
    "fig5_platform_constraint_forces_config1.png": (
        "case_study",
        "fig5_platform_constraint_forces_config1.png",
        _forces("case_study.csv", 1, F4),
    ),
    "fig6_platform_constraint_forces_config2.png": (
        "case_study",
        "fig6_platform_constraint_forces_config2.png",
        _forces("case_study.csv", 2, F4),
    ),
    "fig7_external_and_spring_force_config2.png": (
        "case_study",
        "fig7_external_and_spring_force_config2.png",
        _forces("case_study.csv", 2, EXT),
    ),
    "example_file_driving_forces.png": (
        "example_file",
        "fig3_driving_forces_config1.png",
        _forces("inverse_dynamics.csv", 1, FD),
    ),
    "workspace_singular_prototype.png": ("workspace", "workspace_singular_config1.png", _singular_map(0)),
    "workspace_lock_margin_prototype.png": ("workspace", "workspace_lock_margin.png", _lock_map),
    "workspace_singular_twisted.png": ("workspace_twisted", "workspace_singular_config1.png", _singular_map(0)),
    "cassie_squat_actuator_forces.png": ("cassie", "actuator_forces.png", _chain_forces),
}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def fingerprint(values: np.ndarray) -> dict[str, float | int]:
    """Count, NaN count, min, max, mean and root mean square of the finite values."""
    v = np.asarray(values, dtype=float).ravel()
    f = v[np.isfinite(v)]
    stats: dict[str, float | int] = {"n": int(v.size), "nan": int(v.size - f.size)}
    if f.size:
        stats.update(
            {
                "min": float(f.min()),
                "max": float(f.max()),
                "mean": float(f.mean()),
                "rms": float(np.sqrt(np.mean(f**2))),
            }
        )
    return stats


def run_all(work: Path) -> dict[str, Path]:
    """Run every command of :data:`RUNS` into ``work``; returns each run's output folder."""
    import contextlib
    import io

    from pus3sp.cli import main

    folders = {}
    for name, (argv, _inputs) in RUNS.items():
        out = work / name
        paths = {"OUT": str(out), CASSIE: cassie_sdf() if CASSIE in argv else CASSIE}
        paths.update({a: str(ROOT / a) for a in (EXAMPLE_MOTION, TWISTED, CASSIE_MOTION)})
        args = [paths.get(a, a) for a in argv]
        with contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
        if code != 0:
            raise RuntimeError(f"pus3sp {' '.join(args)} exited {code}")
        folders[name] = out
    return folders


def entries(folders: dict[str, Path]) -> dict[str, dict[str, Any]]:
    """The manifest's entry of every figure, from the runs' output folders (the PNG's hash left out)."""
    out = {}
    for name, (run, written, drawn) in FIGURES.items():
        argv, inputs = RUNS[run]
        out[name] = {
            "command": "pus3sp " + " ".join(argv).replace("OUT", f"out/{run}"),
            "file": written,
            "inputs_sha256": {p: sha256(ROOT / p) for p in inputs},
            "drawn": {k: fingerprint(v) for k, v in drawn(folders[run]).items()},
        }
    return out


def _close(a: float, b: float, scale: float) -> bool:
    return abs(a - b) <= RTOL * scale + ATOL


def differences(committed: dict[str, Any], fresh: dict[str, dict[str, Any]], folder: Path) -> list[str]:
    """Why the committed figures are stale (empty: they are current)."""
    reasons = []
    pngs = {p.name for p in folder.glob("*.png")}
    for name in sorted(pngs - set(committed)):
        reasons.append(f"{name}: in docs/figures but not in the manifest (no script makes it)")
    for name in sorted(set(FIGURES) ^ set(committed)):
        if name in committed:
            reasons.append(f"{name}: in the manifest but no longer made by the script")
    for name, entry in fresh.items():
        old = committed.get(name)
        if old is None:
            reasons.append(f"{name}: not in the manifest")
            continue
        if name not in pngs or sha256(folder / name) != old.get("png_sha256"):
            reasons.append(f"{name}: the committed PNG is not the one the manifest describes")
        for key in ("command", "file", "inputs_sha256"):
            if entry[key] != old.get(key):
                reasons.append(f"{name}: {key} changed ({old.get(key)!r} -> {entry[key]!r})")
        if set(entry["drawn"]) != set(old.get("drawn", {})):
            reasons.append(f"{name}: draws {sorted(entry['drawn'])}, the manifest {sorted(old.get('drawn', {}))}")
            continue
        for quantity, stats in entry["drawn"].items():
            before = old["drawn"][quantity]
            if set(stats) != set(before) or stats["n"] != before["n"] or stats["nan"] != before["nan"]:
                reasons.append(f"{name}: {quantity} {before} -> {stats}")
                continue
            scale = max((abs(stats[k]) for k in ("min", "max", "rms") if k in stats), default=0.0)
            moved = [k for k in ("min", "max", "mean", "rms") if k in stats and not _close(stats[k], before[k], scale)]
            if moved:
                reasons.append(f"{name}: {quantity} {', '.join(f'{k} {before[k]!r} -> {stats[k]!r}' for k in moved)}")
    return reasons


def check() -> list[str]:
    """Run the commands and compare with the committed manifest and PNGs (:func:`differences`)."""
    committed = json.loads(MANIFEST.read_text(encoding="utf-8")) if MANIFEST.exists() else {}
    with tempfile.TemporaryDirectory() as work:
        fresh = entries(run_all(Path(work)))
    return differences(committed.get("figures", {}), fresh, FIGURES_DIR)


def generate() -> None:
    """Run the commands, copy their figures into docs/figures and write the manifest."""
    with tempfile.TemporaryDirectory() as work:
        folders = run_all(Path(work))
        fresh = entries(folders)
        for name, (run, written, _) in FIGURES.items():
            shutil.copyfile(folders[run] / written, FIGURES_DIR / name)
            fresh[name]["png_sha256"] = sha256(FIGURES_DIR / name)
    manifest = {
        "note": "written by scripts/generate_figures.py (its docstring says what is recorded); "
        "tests/test_docs_figures.py fails when a figure is stale",
        "rtol": RTOL,
        "atol": ATOL,
        "figures": fresh,
    }
    MANIFEST.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only check that the committed figures are current")
    args = parser.parse_args()
    if args.check:
        reasons = check()
        for r in reasons:
            print(f"stale: {r}", file=sys.stderr)
        if reasons:
            print("run: PYTHONPATH=src python scripts/generate_figures.py", file=sys.stderr)
            return 1
        print(f"{len(FIGURES)} figures in {FIGURES_DIR} are current")
        return 0
    generate()
    print(f"wrote {len(FIGURES)} figures and {MANIFEST}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
