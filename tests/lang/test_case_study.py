"""The paper's case study as written in specs/helicopter/: structure and numbers.

The expected values are computed here independently of the elaborator, from
plant.toml and the paper's text.
"""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from scipy.linalg import block_diag
from scipy.spatial.transform import Rotation

from hhv.model.expr import evaluate

E_R = {("start", "vc"), ("start", "pc"), ("pc", "vc"), ("vc", "pc"), ("pc", "pc"), ("vc", "vc")}


@pytest.fixture(scope="module")
def plant(specs_dir):
    data = tomllib.loads((specs_dir / "plant.toml").read_text())
    m = {k: np.array(v, dtype=float) for k, v in data.items() if isinstance(v, list)}
    A = block_diag(m["A2"], m["A1"])
    B = block_diag(m["B2"], m["B1"])
    E = block_diag(m["E2"], m["E1"])
    F = block_diag(m["F2"], m["F1"])
    C = m["C"]
    G = -np.linalg.inv(C @ np.linalg.inv(A + B @ F) @ B)
    return dict(A=A, B=B, E=E, F=F, C=C, G=G, Kp=m["Kp"])


def test_show_json_lists_the_regulation_layer_of_figure_6(specs_dir):
    out = subprocess.run([sys.executable, "-m", "hhv", "show", "--format", "json",
                          str(specs_dir / "regulation.hhv")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    regulation = json.loads(out.stdout)["automata"][0]
    assert regulation["name"] == "Regulation"
    assert regulation["modes"] == ["start", "vc", "pc"]
    assert regulation["initial_modes"] == ["start"]
    assert regulation["states"] == {"x_in": 11, "x_out": 4}
    assert regulation["inputs"]["events"] == ["cmd_V", "cmd_P"]
    assert regulation["inputs"]["signals"] == {"r": 4}
    assert regulation["outputs"]["signals"] == {"x_out": 4}
    edges = [(e["source"], e["target"]) for e in regulation["edges"]]
    assert len(edges) == 6 and set(edges) == E_R
    for edge in regulation["edges"]:
        assert edge["events"] == ["cmd_V" if edge["target"] == "vc" else "cmd_P"]
        assert edge["guard"] == "true" and edge["reset"] == "identity"


def test_vc_flow_is_the_closed_loop_of_section_3_2(mission, plant):
    vc = mission.automaton("Regulation").modes["vc"]
    form = vc.flows["x_in"].affine()
    A, B, F, G, E = plant["A"], plant["B"], plant["F"], plant["G"], plant["E"]
    assert np.allclose(form.coefficient("x_in", 11), A + B @ F)
    assert np.allclose(form.coefficient("r", 4), B @ G)
    assert np.allclose(form.coefficient("w", 3), E)
    assert np.allclose(form.constant, 0)
    # the paper's published gains stabilise the substitute plant (docs/plant.md)
    assert np.linalg.eigvals(A + B @ F).real.max() == pytest.approx(-0.480, abs=1e-3)


def test_pc_flow_reduces_to_the_linear_loop_at_zero_attitude(mission, plant):
    pc = mission.automaton("Regulation").modes["pc"]
    assert pc.flows["x_in"].affine() is None  # Omega(Theta) is kept, not linearised
    rng = np.random.default_rng(3)
    x_in = rng.normal(size=11)
    x_in[4:6] = 0.0  # phi = theta = 0
    x_out, r, w = rng.normal(size=4), rng.normal(size=4), rng.normal(size=3)
    x_out[3] = 0.0  # psi = 0, so Omega = I
    values = {"x_in": x_in, "x_out": x_out, "r": r, "w": w}
    A, B, F, G, E, Kp = (plant[k] for k in ("A", "B", "F", "G", "E", "Kp"))
    expected = (A + B @ F) @ x_in - B @ G @ Kp @ x_out + B @ G @ Kp @ r + E @ w
    assert np.allclose(evaluate(pc.flows["x_in"].rhs, values).ravel(), expected)


def test_output_kinematics_rotate_body_velocity_to_the_ground_frame(mission, plant):
    vc = mission.automaton("Regulation").modes["vc"]
    phi, theta, psi = 0.2, -0.3, 1.1
    x_in = np.zeros(11)
    x_in[[0, 1, 8, 9]] = [1.0, -2.0, 0.5, 0.1]  # Vx, Vy, Vz, wz
    x_in[4], x_in[5] = phi, theta
    x_out = np.array([0.0, 0.0, 0.0, psi])
    rate = evaluate(vc.flows["x_out"].rhs, {"x_in": x_in, "x_out": x_out}).ravel()
    body_to_ground = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    assert np.allclose(rate[:3], body_to_ground @ x_in[[0, 1, 8]])
    assert rate[3] == pytest.approx(0.1)


def test_inv_r_bounds_are_in_si_units(mission):
    vc = mission.automaton("Regulation").modes["vc"]
    bounds = {}
    for atom in vc.invariant.continuous:
        form = atom.affine()
        (name, coefficient), = form.coefficients.items()
        index = int(np.flatnonzero(coefficient)[0])
        bounds.setdefault(index, []).append(-form.constant[0, 0] / coefficient[0, index])
    assert sorted(bounds[9]) == pytest.approx([-np.deg2rad(15), np.deg2rad(15)])  # wz
    assert sorted(bounds[0]) == pytest.approx([-3.5, 3.5])  # Vx


def test_mission_system_connects_the_layers(mission):
    system = mission.system("Mission")
    assert [c.name for c in system.components] == ["MissionSupervisor", "OfflinePlanner",
                                                   "Regulation"]
    links = {(c.source, c.source_port, c.target, c.target_port): c for c in system.connections}
    command = links[("OfflinePlanner", "cmd_r", "Regulation", "cmd")]
    assert command.explicit and command.translate("cmd_p") == "cmd_P"
    assert ("OfflinePlanner", "r", "Regulation", "r") in links
    assert ("Regulation", "x_out", "OfflinePlanner", "x_out") in links
    assert ("MissionSupervisor", "cmd_s", "OfflinePlanner", "cmd_s") in links
    assert ("OfflinePlanner", "ref", "MissionSupervisor", "ref") in links
    assert ("OfflinePlanner", "v_P", "MissionSupervisor", "v_P") in links


def test_fault_leads_to_emergency_from_every_mode(mission):
    supervisor = mission.automaton("MissionSupervisor")
    sources = {e.source for e in supervisor.edges if e.target == "Emergency_s"}
    assert sources == set(supervisor.modes) - {"Emergency_s"}
    assert all(e.events == ("Fault",) for e in supervisor.edges if e.target == "Emergency_s")


def test_offline_planner_modes_are_all_connected(mission):
    planner = mission.automaton("OfflinePlanner")
    assert set(planner.modes) == {"Start_p", "PathZ_p", "PathC_p", "Ascend_p", "Hover_p",
                                  "Vel_p", "Descend_p", "Emergency_p"}
    pairs = {(e.source, e.target) for e in planner.edges if e.trigger}
    targets = set(planner.modes) - {"Start_p"}
    assert pairs == {(s, t) for t in targets for s in planner.modes if s != t}
    outputs = {m.name: m.event_outputs.get("cmd_r") for m in planner.modes.values()}
    assert {m for m, c in outputs.items() if c == "cmd_p"} == {"PathC_p", "PathZ_p", "Ascend_p",
                                                               "Descend_p"}
    assert {m for m, c in outputs.items() if c == "cmd_v"} == {"Vel_p", "Emergency_p",
                                                               "Hover_p"}


def test_circle_reference_is_a_linear_flow(mission):
    circle = mission.automaton("OfflinePlanner").modes["PathC_p"]
    form = circle.flows["pv"].affine()
    w = 2 * np.pi / 42
    assert np.allclose(form.coefficient("pv", 2), [[0, -w], [w, 0]])


def test_formation_system_and_its_layers(formation):
    system = formation.system("Formation")
    assert [c.name for c in system.components] == ["FormationSupervisor", "FormationPlanner",
                                                   "Regulation"]
    planner = formation.automaton("FormationPlanner")
    assert set(planner.modes) == {"Start_p", "Hover_p", "ReachFormation_p", "KeepFormation_p",
                                  "CollisionAvoidance_p"}
    links = {(c.source, c.source_port, c.target, c.target_port) for c in system.connections}
    assert ("Regulation", "v_R", "FormationPlanner", "v_R") in links
    supervisor = formation.automaton("FormationSupervisor")
    assert supervisor.states == ()


def test_properties_of_the_case_study_are_declared(mission):
    names = {p.name: p for p in mission.own_properties()}
    assert {"flapping", "tasks_reachable"} <= set(names)
    assert names["flapping"].horizon == 210 and names["flapping"].step == 0.05
    assert names["flapping"].falsify == 0
