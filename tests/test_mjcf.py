"""MJCF legs (``leg: {mjcf: FILE, …}``), read by MuJoCo's compiler, against MuJoCo's own matrices.

The robots are made with MuJoCo itself: example-robot-data's URDFs compiled by MuJoCo (with a free
root body added) and written back as MJCF, a hand-written five-bar with a connect, armature and two
kinds of rotor body (tests/robots/five_bar.xml), and legopt's own exports.  The independent route is
``legopt.checks.mujoco`` (MuJoCo's mass matrix and constraint Jacobian); Pinocchio's own MJCF parser
checks the tree legopt builds from MuJoCo's model.
"""
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from legopt import load
from legopt.checks.mujoco import mujoco_leg_shock_matrix
from legopt.core import shock
from legopt.errors import LegError
from legopt.legs.mjcf import MjcfLeg, mjcf_template
from legopt.legs.mjcf_tree import MjcfTree, tree_model
from legopt.legs.urdf import find_urdf
from legopt.problem.state import CLOSURE_TOL
from legopt.solving.solution import verify
from legopt.solving.strategy import solve

ROBOTS = Path(__file__).parent / "robots"
FIVE_BAR = str(ROBOTS / "five_bar.xml")
QUADRUPEDS = {   # urdf, landing foot, stance feet, configuration (rad)
    "go1": ("go1.urdf", "FL_foot", ("FR_foot", "RL_foot", "RR_foot"), {"FL_thigh_joint": 0.8, "FL_calf_joint": -1.6, "RR_calf_joint": -1.5}),
    "solo12": ("solo12.urdf", "FL_FOOT", ("FR_FOOT", "HL_FOOT", "HR_FOOT"), {"FL_HFE": 0.8, "FL_KFE": -1.6, "HR_KFE": 1.5}),
}


def mjcf_from_urdf(urdf: str, out: Path, armature: dict[str, float] | None = None) -> Path:
    """An MJCF of an example-robot-data URDF, written by MuJoCo: meshes dropped (MuJoCo reads no .dae),
    fixed links kept as bodies (so feet remain), Go1's placeholder base inertia (all six entries 1e-6,
    not positive definite, refused by MuJoCo's compiler) made diagonal, a free joint on the root body,
    and ``armature`` on the named joints."""
    text = find_urdf(urdf).read_text()
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", text, flags=re.S)
    text = text.replace('ixx="1e-6" ixy="1e-6" ixz="1e-6" iyy="1e-6" iyz="1e-6" izz="1e-6"',
                        'ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"')
    text = text.replace("</robot>", '<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco></robot>')
    spec = mujoco.MjSpec.from_string(text)
    spec.worldbody.first_body().add_freejoint()
    for j in spec.joints:
        if armature and j.name in armature:
            j.armature = armature[j.name]
    spec.compile()
    out.write_text(spec.to_xml())
    return out


def R_of(t, **values):
    p = {s.name: s.default * s.to_si for s in t.params} | values
    return shock.transmission(t.build(p))


@pytest.fixture(scope="module")
def quadrupeds(tmp_path_factory):
    d = tmp_path_factory.mktemp("mjcf")
    return {name: mjcf_from_urdf(urdf, d / f"{name}.xml") for name, (urdf, *_ ) in QUADRUPEDS.items()}


@pytest.mark.sim
@pytest.mark.parametrize("name", list(QUADRUPEDS))
def test_a_quadruped_from_mjcf_agrees_with_mujoco(quadrupeds, name):
    _, foot, stance, config = QUADRUPEDS[name]
    path = str(quadrupeds[name])
    t = mjcf_template(MjcfLeg(path, (foot,), stance, configuration=tuple(config.items())))
    R = R_of(t)
    np.testing.assert_allclose(mujoco_leg_shock_matrix(path, feet=[foot], stance=stance, angles=config), R, rtol=0, atol=1e-9)
    # control: MuJoCo without the stance feet is another robot
    assert np.abs(mujoco_leg_shock_matrix(path, feet=[foot], angles=config) - R).max() > 1e-4


@pytest.mark.sim
@pytest.mark.parametrize("name", list(QUADRUPEDS))
def test_the_tree_legopt_builds_is_the_one_pinocchios_mjcf_parser_reads(quadrupeds, name):
    """legopt builds its Pinocchio model from MuJoCo's compiled one; Pinocchio's own MJCF parser, an
    independent reading of the same file, gives the same joint-space inertia at random angles."""
    path = quadrupeds[name]
    ours, _ = tree_model(MjcfTree(path), skip=set(), remainders={}, stance=[])
    theirs = pin.buildModelFromMJCF(str(path))
    rng = np.random.default_rng(3)
    for _ in range(3):
        q1, q2 = pin.neutral(ours), pin.neutral(theirs)
        for j in range(2, ours.njoints):
            x = rng.uniform(-1, 1)
            q1[ours.joints[j].idx_q] = x
            q2[theirs.joints[theirs.getJointId(ours.names[j])].idx_q] = x
        H1, H2 = pin.crba(ours, ours.createData(), q1), pin.crba(theirs, theirs.createData(), q2)
        np.testing.assert_allclose(np.triu(H1), np.triu(H2), rtol=0, atol=1e-12)


@pytest.mark.sim
def test_the_five_bar_fixture_agrees_with_mujoco_and_reads_each_feature():
    t = mjcf_template(MjcfLeg(FIVE_BAR, ("foot",)))
    leg = t.build({s.name: s.default * s.to_si for s in t.params})
    defaults = {s.name: s.default for s in t.params}
    assert defaults["hip_a_armature"] == 0.01 and defaults["knee_b_armature"] == 0.002
    assert defaults["hip_b_gear"] == 12.0 and abs(defaults["hip_b_rotor_inertia"] - 3e-5) < 1e-15   # case 2, its axial inertia
    (belt,) = leg.rotors                                   # the belt-driven knee motor: housed in the torso at 9 (hip_a + knee_a)
    assert belt.housing == 0 and belt.rates == ((1, 9.0), (2, 9.0))
    assert leg.closures[0].plane is not None
    R = shock.transmission(leg)
    np.testing.assert_allclose(mujoco_leg_shock_matrix(FIVE_BAR, feet=["foot"]), R, rtol=0, atol=1e-9)
    # controls: each feature changes R
    for off in (dict(hip_b_gear=1.0), dict(hip_a_armature=0.0), dict(hip_b_rotor_inertia=0.0)):
        assert np.abs(R_of(t, **off) - R).max() > 1e-5, off


@pytest.mark.sim
def test_passive_joints_close_an_mjcf_loop_as_mujoco_closes_it():
    config = {"hip_a": 0.04, "knee_a": -0.03}            # from the pose the file is written in (qpos0 = 0)
    t = mjcf_template(MjcfLeg(FIVE_BAR, ("foot",), configuration=tuple(config.items()), passive=("hip_b", "knee_b")))
    R = R_of(t)
    np.testing.assert_allclose(mujoco_leg_shock_matrix(FIVE_BAR, feet=["foot"], angles=config, passive=("hip_b", "knee_b")), R,
                               rtol=0, atol=1e-9)
    assert np.abs(mujoco_leg_shock_matrix(FIVE_BAR, feet=["foot"], angles=config) - R).max() > 1e-4      # control: left open
    with pytest.raises(LegError, match=r"loop 'distal' is open by [0-9.e-]+ m at this configuration"):
        R_of(mjcf_template(MjcfLeg(FIVE_BAR, ("foot",), configuration=tuple(config.items()))))


@pytest.mark.sim
@pytest.mark.subprocess
def test_legopts_own_export_reads_back_to_the_same_R(tmp_path):
    """A template leg with rotors on both joints, exported by ``legopt export --mjcf`` (each rotor a
    body on its joint's parent, its hinge tied by a joint equality, free tilts and drifts), read back
    as an MJCF leg: the rotors come back as the paper's case 2, with their inertia and gear, and R
    as legopt computed it for the template."""
    sets = dict(ankle_gear=15, ankle_rotor_inertia=1e-4, knee_rotor_inertia=2e-4, knee_gear=10)
    problem = load("fig5", settings=sets)
    xml = tmp_path / "fig5.xml"
    r = subprocess.run([sys.executable, "-m", "legopt", "export", "fig5", "--mjcf", str(xml)] + sum((["--set", f"{k}={v}"] for k, v in sets.items()), []),
                       cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    Q = d.site_xpos[m.site("Q").id] - d.xpos[m.body("torso").id]
    t = mjcf_template(MjcfLeg(str(xml), ("P",), Q=tuple(Q), planar=True))
    got = {s.name: s.default for s in t.params}
    assert got["knee_gear"] == 10 and got["ankle_gear"] == 15
    assert abs(got["knee_rotor_inertia"] - 2e-4) < 1e-15 and abs(got["ankle_rotor_inertia"] - 1e-4) < 1e-15
    want = shock.transmission(problem.leg(problem.environment()))
    np.testing.assert_allclose(R_of(t), want, rtol=0, atol=1e-12)
    assert np.abs(R_of(t, knee_gear=1.0) - want).max() > 1e-4        # control: the gear read back matters


@pytest.mark.sim
def test_armature_is_the_reflected_inertia_alone_not_case_2(quadrupeds):
    """MuJoCo's armature a = J n² on Solo-12's front-left joints against the paper's case 2 with the
    rotor J, n on the same joints: the two differ (armature leaves out the rotor's turning with its
    housing), each agrees with its own independent route, and case 2 tends to armature as n grows at
    J n² fixed."""
    _, foot, stance, config = QUADRUPEDS["solo12"]
    J, n = 6e-6, 9.0
    joints = ("FL_HAA", "FL_HFE", "FL_KFE")
    path = mjcf_from_urdf("solo12.urdf", quadrupeds["solo12"].parent / "solo12-armature.xml", dict.fromkeys(joints, J * n * n))
    t = mjcf_template(MjcfLeg(str(path), (foot,), stance, configuration=tuple(config.items())))
    armature = shock.sigma_max(R_of(t))
    np.testing.assert_allclose(R_of(t), mujoco_leg_shock_matrix(str(path), feet=[foot], stance=stance, angles=config), rtol=0, atol=1e-9)
    bare = {f"{j}_armature": 0.0 for j in joints}
    case2 = shock.sigma_max(R_of(t, **bare, **{f"{j}_rotor_inertia": J for j in joints}, **{f"{j}_gear": n for j in joints}))
    none = shock.sigma_max(R_of(t, **bare))
    assert abs(case2 - armature) > 1e-4 * armature                      # they are not the same model
    big = shock.sigma_max(R_of(t, **bare, **{f"{j}_rotor_inertia": J * n * n / 1e4 for j in joints}, **{f"{j}_gear": 100.0 for j in joints}))
    assert abs(big - armature) < abs(case2 - armature) / 5              # n → ∞ at J n² = a: case 2 → armature
    print(f"\nSolo-12 FL landing, three feet in stance: sigma_max no rotors {none:.6g}, case 2 (J {J:g}, n {n:g}) {case2:.6g}, "
          f"armature J n^2 = {J * n * n:g}: {armature:.6g} ({100 * (armature - case2) / case2:+.2f} % from case 2)")


def five_bar_problem(tmp_path, free: bool = True) -> Path:
    f = tmp_path / "five-bar-mjcf.yaml"
    # angles from the pose the file is written in (its qpos0, the closed touchdown pose)
    params = "parameters:\n" + "".join(f"  q_{j}: {{min: -12, max: 12, init: 0}}\n" for j in ("hip_a", "knee_a", "hip_b", "knee_b")) if free else ""
    f.write_text(f"description: the five-bar fixture, its touchdown posture free\nleg:\n  mjcf: {FIVE_BAR}\n  foot: foot\n" + params)
    return f


@pytest.mark.sim
def test_an_mjcf_loop_with_its_posture_free_solves_with_the_loop_closed(tmp_path):
    problem = load(str(five_bar_problem(tmp_path)))
    assert problem.free_loops == ("distal",)
    sol = solve(problem)
    assert sol.status == "solved" and sol.certificate.certified
    gap = next(c for c in sol.verification.constraints if c.label.startswith("loop distal"))
    assert gap.lhs <= CLOSURE_TOL
    angles = {n: math.radians(sol.values[f"q_{n}"]) for n in ("hip_a", "knee_a", "hip_b", "knee_b")}
    np.testing.assert_allclose(mujoco_leg_shock_matrix(FIVE_BAR, feet=["foot"], angles=angles), sol.verification.R[0], rtol=0, atol=1e-9)
    assert sol.sigma_max < verify(problem, {f.name: f.init for f in problem.free}).sigma_max


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.subprocess
def test_mjcf_legs_through_the_tool(tmp_path):
    f = five_bar_problem(tmp_path)
    run = lambda *a: subprocess.run([sys.executable, "-m", "legopt", *a], cwd=tmp_path, capture_output=True, text=True)
    ev = run("evaluate", str(f), "--json")
    assert ev.returncode == 0, ev.stderr
    R = np.array(json.loads(ev.stdout)["R"])
    np.testing.assert_allclose(R, mujoco_leg_shock_matrix(FIVE_BAR, feet=["foot"]), rtol=0, atol=1e-9)
    sol = run("solve", str(f), "--json")
    assert sol.returncode == 0, sol.stderr
    out = json.loads(sol.stdout)
    assert out["status"] == "solved" and out["certificate"]["certified"]
    (tmp_path / "fixed").mkdir()
    fixed = five_bar_problem(tmp_path / "fixed", free=False)
    fixed.write_text(fixed.read_text().replace("  foot: foot\n", "  foot: foot\n  passive: [hip_b, knee_b]\n"))
    sw = run("sweep", str(fixed), "--over", "q_hip_a=-3:3:4", "--out", str(tmp_path / "sw"))
    assert sw.returncode == 0, sw.stderr
    assert run("show", str(fixed)).returncode == 0


WELD = '<equality><weld body1="torso" body2="lower_b"/></equality>'


@pytest.mark.parametrize("edit, message", [
    (lambda x: x.replace('<freejoint name="root"/>', ""), "has no free root body"),
    (lambda x: x.replace("</equality>", '<weld name="w" body1="upper_a" body2="upper_b"/></equality>'), "equality w is a weld equality"),
    (lambda x: x.replace('<joint name="knee_a" axis="0 1 0"/>', '<joint name="knee_a" type="slide" axis="0 0 1"/>'), "joint 'knee_a' on the leg is a slide joint"),
    (lambda x: x.replace('<joint name="knee_b" axis="0 1 0" armature="0.002"/>', '<joint name="knee_b" type="ball"/>'), "joint 'knee_b' on the leg is a ball joint"),
    (lambda x: x.replace("</tendon>", '<fixed name="spare"><joint joint="knee_b" coef="1"/></fixed></tendon>'), "tendon 'spare' is not a rotor's tie"),
    (lambda x: x.replace('polycoef="0 12 0 0 0"', 'polycoef="0 12 0.5 0 0"'), "couples 'hip_b_rotor' and 'hip_b' nonlinearly"),
    (lambda x: x.replace('<joint name="hip_b_gear" joint1="hip_b_rotor" joint2="hip_b"', '<joint name="hip_b_gear" joint1="knee_b" joint2="hip_b"'),
     "neither of which is a rotor body's hinge"),
])
@pytest.mark.slow
@pytest.mark.subprocess
def test_what_legopt_cannot_represent_is_one_line_and_exit_2(tmp_path, edit, message):
    xml = tmp_path / "bad.xml"
    xml.write_text(edit(Path(FIVE_BAR).read_text()))
    f = tmp_path / "bad.yaml"
    f.write_text(f"leg:\n  mjcf: {xml}\n  foot: foot\n")
    r = subprocess.run([sys.executable, "-m", "legopt", "evaluate", str(f)], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert r.stdout == ""


@pytest.mark.parametrize("leg, message", [
    ("  mjcf: nowhere.xml\n  foot: foot\n", "mjcf 'nowhere.xml': no such file"),
    (f"  mjcf: {FIVE_BAR}\n  foot: toe\n", "foot 'toe' is neither a site nor a body of it"),
    (f"  mjcf: {FIVE_BAR}\n  foot: foot\n  base: torso\n", "leg.base"),
    (f"  mjcf: {FIVE_BAR}\n  foot: foot\n  passive: [hip_x]\n", "passive names 'hip_x', which is not a joint of any loop"),
])
@pytest.mark.slow
@pytest.mark.subprocess
def test_bad_mjcf_leg_input_is_one_line_and_exit_2(tmp_path, leg, message):
    f = tmp_path / "bad.yaml"
    f.write_text("leg:\n" + leg)
    r = subprocess.run([sys.executable, "-m", "legopt", "evaluate", str(f)], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.sim
def test_rotors_housed_anywhere_and_on_the_rest_of_the_robot_agree_with_mujoco(quadrupeds, tmp_path):
    """Go1 with its front-left knee motor in the hip link, tied by a fixed tendon to the thigh's and
    the calf's rates (the rod drive of Unitree's legs: n (q̇_thigh + r q̇_calf)), and a rotor geared to
    a rear calf (the rest of the robot: its tie a constraint there), against MuJoCo; controls: either
    tie removed changes R."""
    import xml.etree.ElementTree as ET
    _, foot, stance, config = QUADRUPEDS["go1"]
    tree = ET.parse(quadrupeds["go1"])
    root = tree.getroot()
    body = {b.get("name"): b for b in root.iter("body")}
    ET.SubElement(body["FL_hip"], "body", name="FL_knee_motor", pos="0 0.08 0").extend([
        ET.Element("joint", name="FL_knee_motor", axis="0 1 0"),
        ET.Element("inertial", pos="0 0 0", mass="0.05", diaginertia="6e-5 1e-4 6e-5")])
    ET.SubElement(body["RR_thigh"], "body", name="RR_calf_motor", pos="0 0 0").extend([
        ET.Element("joint", name="RR_calf_motor", axis="0 1 0"),
        ET.Element("inertial", pos="0 0 0", mass="0.05", diaginertia="6e-5 1e-4 6e-5")])
    tendon = ET.SubElement(root, "tendon")
    belt = ET.SubElement(tendon, "fixed", name="rod")
    for j, c in (("FL_knee_motor", 1.0), ("FL_thigh_joint", -6.33), ("FL_calf_joint", -6.33 * 1.5)):
        ET.SubElement(belt, "joint", joint=j, coef=repr(c))
    eq = ET.SubElement(root, "equality")
    ET.SubElement(eq, "tendon", name="knee_rod", tendon1="rod")
    ET.SubElement(eq, "joint", name="rear_gear", joint1="RR_calf_motor", joint2="RR_calf_joint", polycoef="0 9 0 0 0")
    path = tmp_path / "go1-rotors.xml"
    tree.write(path)
    t = mjcf_template(MjcfLeg(str(path), (foot,), stance, configuration=tuple(config.items())))
    leg = t.build({s.name: s.default * s.to_si for s in t.params})
    (rod,) = leg.rotors
    assert rod.housing == 1 and [c for _, c in rod.rates] == [6.33, 6.33 * 1.5]      # housed in FL_hip, body 1
    R = shock.transmission(leg)
    np.testing.assert_allclose(mujoco_leg_shock_matrix(str(path), feet=[foot], stance=stance, angles=config), R, rtol=0, atol=1e-9)
    for name in ("knee_rod", "rear_gear"):
        cut = ET.parse(path)
        eqs = cut.getroot().find("equality")
        eqs.remove(next(e for e in eqs if e.get("name") == name))
        if name == "knee_rod":
            cut.getroot().remove(cut.getroot().find("tendon"))
        other = tmp_path / f"go1-no-{name}.xml"
        cut.write(other)
        assert np.abs(mujoco_leg_shock_matrix(str(other), feet=[foot], stance=stance, angles=config) - R).max() > 1e-6, name


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.subprocess
@pytest.mark.parametrize("name, feet", [("five-bar-posture", ("P",)), ("go1-coupled-knee", ("P",)), ("solo12-trot", ("P1", "P2"))])
def test_legopts_own_exports_of_mechanisms_read_back_to_the_same_R(tmp_path, name, feet):
    """``legopt export --mjcf`` of a loop (a connect), a coupled rotor (a fixed tendon's equality) with
    stance feet (connects to the world), and two feet landing together, read back as MJCF legs: R as
    legopt computes it for the problem itself."""
    problem = load(name)
    leg = problem.leg(problem.environment())
    xml = tmp_path / f"{name}.xml"
    r = subprocess.run([sys.executable, "-m", "legopt", "export", name, "--mjcf", str(xml)], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    E = np.asarray(d.xmat[1]).reshape(3, 3)
    Q = E.T @ (d.site_xpos[m.site("Q").id] - d.xpos[1])
    t = mjcf_template(MjcfLeg(str(xml), feet, Q=tuple(Q), planar=leg.planar, together=leg.together))
    np.testing.assert_allclose(R_of(t), shock.transmission(leg), rtol=0, atol=1e-12)
    if name == "go1-coupled-knee":                      # control: the coupled rotor read back matters
        bare = mjcf_template(MjcfLeg(str(xml), feet, Q=tuple(Q)))
        built = bare.build({s.name: s.default * s.to_si for s in bare.params})
        from dataclasses import replace
        assert np.abs(shock.transmission(replace(built, rotors=())) - shock.transmission(leg)).max() > 1e-6


@pytest.mark.sim
@pytest.mark.subprocess
def test_an_edit_in_a_file_the_mjcf_includes_is_another_robot(tmp_path):
    """The five-bar fixture split in two (a main file that only includes the robot): an edited mass
    in the included file gives another structure (another NLP and kernels, not the old one's) and
    another problem identity (a parameter set of the old robot no longer applies); the main file's
    bytes did not change.  The identity is the same in another process and for a copy of the folder
    elsewhere (it names the robot, not the run or the place)."""
    from legopt.output.params import problem_identity
    (tmp_path / "robot.xml").write_text(Path(FIVE_BAR).read_text())
    main = tmp_path / "main.xml"
    main.write_text('<mujoco model="split">\n  <include file="robot.xml"/>\n</mujoco>\n')
    f = tmp_path / "split.yaml"
    f.write_text(f"description: the five-bar fixture through an include\nleg:\n  mjcf: {main}\n  foot: foot\n")
    before = load(str(f))
    other = subprocess.run([sys.executable, "-c", "import sys, legopt; from legopt.output.params import problem_identity; "
                            "print(problem_identity(legopt.load(sys.argv[1])))", str(f)], capture_output=True, text=True, timeout=300)
    assert other.returncode == 0, other.stderr
    assert other.stdout.split()[-1] == problem_identity(before)
    moved = tmp_path / "elsewhere"                       # the folder copied: the same robot
    moved.mkdir()
    for name in ("robot.xml", "main.xml"):
        (moved / name).write_text((tmp_path / name).read_text())
    (moved / "split.yaml").write_text(f.read_text().replace(str(main), str(moved / "main.xml")))
    assert problem_identity(load(str(moved / "split.yaml"))) == problem_identity(before)
    text = (tmp_path / "robot.xml").read_text()
    assert 'mass="0.12"' in text
    (tmp_path / "robot.xml").write_text(text.replace('mass="0.12"', 'mass="0.14"', 1))
    after = load(str(f))
    assert problem_identity(after) != problem_identity(before)
    assert after.template.identity != before.template.identity
    assert not np.allclose(verify(after, {}).R[0], verify(before, {}).R[0], rtol=1e-6, atol=0)
