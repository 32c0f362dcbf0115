"""The closed-chain engine's memory: estimated before a run, and a run that cannot fit is refused up front
(issue 24, item 2: "any N refused up front with the memory it would need if it cannot fit")."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from pus3sp.closedchain import trajectory_inverse_dynamics
from pus3sp.closedchain.forces import bytes_per_sample
from pus3sp.closedchain.motion import JointMotion
from pus3sp.errors import InputError
from pus3sp.library import build_delta, build_fourbar


def _motion(joints: list[str], amp: float, n: int) -> JointMotion:
    def law(t):
        t = np.asarray(t)[:, None]
        one = np.ones(len(joints))
        return amp * np.sin(2 * t) * one, 2 * amp * np.cos(2 * t) * one, -4 * amp * np.sin(2 * t) * one

    return JointMotion.from_function(joints, np.linspace(0.0, 1.0, n), law)


def _peak(chain, motion) -> int:
    tracemalloc.start()
    try:
        trajectory_inverse_dynamics(chain, motion)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize(
    ("build", "joints", "amp"), [(build_fourbar, ["crank"], 0.3), (build_delta, ["px", "py", "pz"], 0.02)]
)
def test_the_estimate_bounds_the_memory_each_sample_takes(build, joints, amp):
    """The peak's growth per sample (numpy's allocations, traced), between 1000 and 3000 samples after a warm
    run: at most the estimate, and at least a third of it (the estimate is not vacuous: measured 0.61 of
    it on both before the joint wrenches came without their cut maps; 0.79 on both since)."""
    chain = build()
    _peak(chain, _motion(joints, amp, 200))
    per_sample = (_peak(chain, _motion(joints, amp, 3000)) - _peak(chain, _motion(joints, amp, 1000))) / 2000
    estimate = bytes_per_sample(chain, len(chain.actuated))
    assert estimate / 3.0 <= per_sample <= estimate


def test_a_run_that_cannot_fit_is_refused_before_it_starts_with_the_memory_it_needs(monkeypatch):
    """With 1 MB available (half of it the budget), 1000 samples of the four-bar (2.91 kB each: 2.91 MB) are
    refused, naming what they would need."""
    import pus3sp.resources

    monkeypatch.setattr(pus3sp.resources, "available_memory_bytes", lambda: 1_000_000)
    chain = build_fourbar()
    need = 1000 * bytes_per_sample(chain, 1)
    with pytest.raises(InputError, match=r"over 1e\+03 samples.*would need about 2\.\d+ MB") as err:
        trajectory_inverse_dynamics(chain, _motion(["crank"], 0.3, 1000))
    assert f"would need about {need / 1e6:.3g} MB" in str(err.value)


def test_the_command_refuses_it_as_bad_input(tmp_path, monkeypatch, capsys):
    import pus3sp.resources
    from pus3sp.cli import main
    from pus3sp.library.planar import FourBarParams, fourbar_urdf

    model = tmp_path / "fourbar.urdf"
    model.write_text(fourbar_urdf(FourBarParams()), encoding="utf-8")
    t = np.linspace(0.0, 1.0, 1000)
    rows = ["t_s,q_crank"] + [f"{float(x)!r},{float(0.3 * np.sin(2 * x))!r}" for x in t]
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    monkeypatch.setattr(pus3sp.resources, "available_memory_bytes", lambda: 1_000_000)
    out = tmp_path / "out"
    assert main(["closed-chain", "--model", str(model), "--motion", str(tmp_path / "m.csv"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "would need about" in err and "Traceback" not in err
    assert not out.exists()
