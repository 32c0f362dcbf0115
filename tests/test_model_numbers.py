"""No model data is dropped: every number of a URDF's inertials, joints and limits is read in Python before
Pinocchio sees the file (urdfdom drops an inertial it cannot parse and leaves the link massless, with a line
on stderr only), and what the loader is given is what the model holds."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pus3sp.cli import main
from pus3sp.closedchain import load_closed_chain
from pus3sp.errors import URDFError
from pus3sp.library import FourBarParams, fourbar_urdf

TEXT = fourbar_urdf(FourBarParams())


def _mass_attribute() -> str:
    return re.search(r'<mass value="[^"]+"\s*/>', TEXT).group(0)


@pytest.mark.parametrize("bad", ["0,6", "O", "nan", "1_0", "inf", "0.6 0.2"])
def test_a_mass_that_is_not_a_plain_number_is_refused_naming_the_value_and_its_line(bad):
    text = TEXT.replace(_mass_attribute(), f'<mass value="{bad}"/>', 1)
    line = text[: text.index(f'value="{bad}"')].count("\n") + 1
    with pytest.raises(URDFError, match=rf"line {line}: <mass value='{re.escape(bad)}'>"):
        load_closed_chain(text)


def test_an_inertia_component_that_is_not_a_number_is_refused():
    text = re.sub(r'ixy="[^"]+"', 'ixy="O"', TEXT, count=1)
    with pytest.raises(URDFError, match=r"<inertia ixy='O'>"):
        load_closed_chain(text)


def test_a_joint_origin_with_a_comma_is_refused():
    text = re.sub(
        r'(<joint name="rocker"[^>]*>\s*<parent[^>]*/>\s*<child[^>]*/>\s*<origin xyz=")([^"]+)"',
        r'\g<1>0,4 0 0"',
        TEXT,
        count=1,
    )
    assert text != TEXT
    with pytest.raises(URDFError, match=r"<origin xyz='0,4 0 0'> \(in a <joint>\)"):
        load_closed_chain(text)


def test_the_command_refuses_a_comma_mass_with_exit_2(tmp_path, capsys):
    urdf = tmp_path / "m.urdf"
    urdf.write_text(TEXT.replace(_mass_attribute(), '<mass value="0,3"/>', 1), encoding="utf-8")
    (tmp_path / "m.csv").write_text("t_s,q_crank\n0.0,0.0\n0.1,0.1\n", encoding="utf-8")
    code = main(
        ["closed-chain", "--model", str(urdf), "--motion", str(tmp_path / "m.csv"), "--out", str(tmp_path / "o")]
    )
    assert code == 2
    assert "<mass value='0,3'>" in capsys.readouterr().err


def test_every_mass_the_file_gives_is_in_the_model():
    """The masses written in the file, read here with a regular expression, are the model's, link by link."""
    chain = load_closed_chain(TEXT)
    written = sorted(float(m) for m in re.findall(r'<mass value="([^"]+)"', TEXT))
    held = sorted(float(chain.model.inertias[j].mass) for j in range(1, chain.model.njoints))
    np.testing.assert_allclose(held, written[-len(held) :], rtol=0, atol=0)


def test_gravity_is_set_at_load():
    chain = load_closed_chain(TEXT, gravity=(0.0, 0.0, -1.62))
    np.testing.assert_array_equal(chain.model.gravity.linear, [0.0, 0.0, -1.62])
    with pytest.raises(Exception, match=r"three finite numbers"):
        load_closed_chain(TEXT, gravity=(0.0, float("nan"), 0.0))


def test_dir_of_the_package_lists_its_public_names_only():
    import pus3sp

    names = dir(pus3sp)
    assert "trajectory_inverse_dynamics" in names and "__version__" in names
    assert not [n for n in names if n.startswith("_") and n != "__version__"]
