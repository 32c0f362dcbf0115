"""The loader: a URDF with <loop_joint> elements becomes a Pinocchio model with CONTACT_3D closures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.errors import URDFError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.model.urdf import mechanism_urdf
from pus3sp.params import MechanismParams

TEXT = mechanism_urdf(MechanismParams())


def test_dimensions_of_the_tree_and_of_the_closures(mech):
    chain = mech.chain
    assert (chain.model.nq, chain.model.nv) == (13, 13)  # 3 at S + slide + 3 x (P + 2 U)
    assert len(chain.constraints) == 3
    assert all(c.type == pin.ContactType.CONTACT_3D for c in chain.constraints)
    assert chain.nc == 9


def test_the_committed_file_loads_like_the_generated_text(mech):
    from_file = build_mechanism(MechanismParams(), urdf=Path(__file__).resolve().parent.parent / "urdf" / "pus3sp.urdf")
    assert from_file.chain.urdf_text == mech.chain.urdf_text


def test_closures_are_discovered_from_the_file_alone():
    chain = load_closed_chain(TEXT)
    model = chain.model
    pairs = [(model.names[c.joint1_id], model.names[c.joint2_id]) for c in chain.constraints]
    assert pairs == [("U1_b", "slide"), ("U2_b", "slide"), ("U3_b", "slide")]
    assert chain.actuated == ("P1", "P2", "P3")


def test_cut_points_coincide_at_the_zero_configuration(mech):
    data = mech.chain.model.createData()
    pin.forwardKinematics(mech.chain.model, data, pin.neutral(mech.chain.model))
    for c in mech.chain.constraints:
        p1 = (data.oMi[c.joint1_id] * c.joint1_placement).translation
        p2 = (data.oMi[c.joint2_id] * c.joint2_placement).translation
        assert np.linalg.norm(p1 - p2) <= 1e-15


def test_closure_naming_a_missing_link_is_an_error():
    bad = TEXT.replace('<link2 link="platform_A2"', '<link2 link="platform_A9"')
    with pytest.raises(URDFError, match=r"'S_A2'.*names link 'platform_A9', which is not in the URDF"):
        load_closed_chain(bad)


def test_unsupported_loop_type_is_an_error():
    bad = TEXT.replace('<loop_joint name="S_A1" type="spherical">', '<loop_joint name="S_A1" type="universal">')
    with pytest.raises(URDFError, match="type='universal' is not supported"):
        load_closed_chain(bad)


def test_cut_frames_that_do_not_coincide_are_an_error():
    bad = TEXT.replace('<link1 link="rod3_tip" xyz="0 0 0"', '<link1 link="rod3_tip" xyz="0 0 0.01"')
    with pytest.raises(URDFError, match=r"'S_A3'.*1\.000e-02 m apart"):
        load_closed_chain(bad)


def test_missing_side_of_a_closure_is_an_error():
    bad = TEXT.replace('    <link2 link="platform_A1" xyz="0 0 0" rpy="0 0 0"/>\n', "")
    with pytest.raises(URDFError, match="missing <link2"):
        load_closed_chain(bad)


def test_malformed_xml_is_an_error():
    with pytest.raises(URDFError, match="not well-formed XML"):
        load_closed_chain(TEXT[:-30])


def test_tree_without_closures_is_an_error():
    start = TEXT.index("  <loop_joint")
    end = TEXT.rindex("</loop_joint>") + len("</loop_joint>\n")
    with pytest.raises(URDFError, match="declares no <loop_joint>"):
        load_closed_chain(TEXT[:start] + TEXT[end:])


def test_transmission_naming_an_unknown_joint_is_an_error():
    with pytest.raises(URDFError, match="names joint 'P7'"):
        load_closed_chain(TEXT.replace('<joint name="P3"><hardwareInterface>', '<joint name="P7"><hardwareInterface>'))


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(URDFError, match="cannot read URDF file"):
        load_closed_chain(tmp_path / "none.urdf")


def test_a_urdf_that_does_not_match_the_parameters_is_refused(tmp_path):
    f = tmp_path / "other.urdf"
    f.write_text(mechanism_urdf(MechanismParams(a=0.21)))
    with pytest.raises(URDFError, match="does not match the parameters"):
        build_mechanism(MechanismParams(), urdf=f)


def test_a_negative_mass_is_refused_naming_the_file_and_the_body(tmp_path):
    text = (Path(__file__).resolve().parent / "data" / "four_bar.urdf").read_text()
    first = text.index('<mass value="')
    end = text.index('"', first + len('<mass value="'))
    bad = tmp_path / "negative.urdf"
    bad.write_text(text[:first] + '<mass value="-1.0' + text[end:])
    with pytest.raises(URDFError, match=r"negative\.urdf: the body moved by joint .* has mass -1\.0 kg"):
        load_closed_chain(bad)


def test_a_loader_error_names_the_file(tmp_path):
    plain = tmp_path / "tree.urdf"
    plain.write_text('<robot name="r"><link name="a"/></robot>')
    with pytest.raises(URDFError, match=r"tree\.urdf: the URDF declares no <loop_joint>"):
        load_closed_chain(plain)
