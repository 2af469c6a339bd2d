"""LMI certificates with known answers, and witnesses that replay. A certificate is
never produced for an unstable loop, nor stability proved for modes that switch
unstably."""

import json
import subprocess
import sys
import textwrap
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from hhv.check.runner import check_file
from hhv.check.verdict import Verdict
from hhv.control import lmi
from hhv.control.hinf import design, gamma_star, hinf_norm

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def results(tmp_path, text):
    path = tmp_path / "loop.hhv"
    path.write_text(textwrap.dedent(text))
    return {r.property: r for r in check_file(path)}


# x' = -a x + b w with |w| <= h: the smallest invariant interval is |x| <= b h / a
SCALAR = """\
automaton P {
  state x;
  input disturbance w in box(-%(h)s, %(h)s);
  mode m { flow { der(x) = -%(a)s * x + %(b)s * w; } }
  initial m { x in point(0); }
}
automaton Q {
  mode n { }
  initial n { }
}
system S = P || Q;
property inside on S: bounded P.m abs(P.x) < %(limit)s;
property tf on S: hinf P.m from w to P.x below %(gamma)s;
"""


def scalar(tmp_path, a=2.0, b=3.0, h=0.5, limit=1.0, gamma=2.0):
    return results(tmp_path, SCALAR % dict(a=a, b=b, h=h, limit=limit, gamma=gamma))


def test_scalar_invariant_interval_by_hand(tmp_path):
    found = scalar(tmp_path)["inside"]        # b h / a = 0.75 < 1
    assert found.verdict is Verdict.PROVED
    assert found.margin == pytest.approx(1.0 - 0.75, abs=2e-3)
    upper, lower = found.certificate["constraints"]   # x < 1 and x > -1
    for entry in (upper, lower):
        assert entry["bound"] == pytest.approx(0.75, abs=2e-3) and entry["bound"] >= 0.75 - 1e-9
        assert entry["solver"]["status"] == "optimal"


def test_scalar_violation_has_a_replayable_wind(tmp_path):
    found = scalar(tmp_path, limit=0.7)["inside"]   # the constant gust w = h reaches 0.75
    assert found.verdict is Verdict.VIOLATED
    witness = found.witness
    assert witness["kind"] == "disturbance signal" and witness["value"] >= 0.7
    # replay with an ODE solver: hold each wind value until the next segment
    segments = witness["disturbance"]
    x, t = np.array(witness["initial_state"]), 0.0
    for k, segment in enumerate(segments):
        end = segments[k + 1]["from_s"] if k + 1 < len(segments) else witness["time_s"]
        w = segment["w"][0]
        x = solve_ivp(lambda _t, y, w=w: -2.0 * y + 3.0 * w, (t, end), x, rtol=1e-10,
                      atol=1e-12).y[:, -1]
        t = end
    assert abs(x[0]) >= 0.7


def test_scalar_hinf_norm(tmp_path):
    # 3 / (s + 2): norm 1.5 at frequency 0
    found = scalar(tmp_path, gamma=1.6)["tf"]
    assert found.verdict is Verdict.PROVED
    assert found.certificate["hamiltonian_norm"] == pytest.approx(1.5, rel=1e-6)
    assert found.margin == pytest.approx(0.1, rel=1e-4)
    refuted = scalar(tmp_path, gamma=1.4)["tf"]
    assert refuted.verdict is Verdict.VIOLATED
    assert refuted.witness["gain"] >= 1.4


def test_unstable_loop_gets_no_certificate(tmp_path):
    found = scalar(tmp_path, a=-1.0)                # x' = x + 3 w
    assert found["inside"].verdict is Verdict.UNKNOWN
    assert "not asymptotically stable" in found["inside"].message
    assert found["tf"].verdict is Verdict.UNKNOWN
    certificate = lmi.invariant_ellipsoid([[1.0]], [[3.0]], [0.5], [[1.0]], [1.0])
    assert not certificate.verified
    assert not lmi.bounded_real([[1.0]], [[1.0]], [[1.0]], [[0.0]], 10.0).verified
    assert not lmi.common_lyapunov([np.array([[1.0]])]).verified


# Two stable modes (eigenvalues -0.1 +- 1.41j) whose switching diverges: each spirals with
# a different aspect ratio, and switching at the right moments gains energy.
A1 = np.array([[-0.1, 1.0], [-2.0, -0.1]])
A2 = np.array([[-0.1, 2.0], [-1.0, -0.1]])


def test_stable_modes_that_switch_unstably_are_not_proved():
    assert max(np.linalg.eigvals(A1).real) < 0 and max(np.linalg.eigvals(A2).real) < 0
    assert not lmi.common_lyapunov([A1, A2]).verified
    counterexample = lmi.switching_counterexample([A1, A2])
    assert counterexample["kind"] == "periodic switching"
    t1, t2 = counterexample["times_s"]
    monodromy = expm(A2 * t2) @ expm(A1 * t1)
    assert max(abs(np.linalg.eigvals(monodromy))) > 1


def test_switching_property(tmp_path):
    text = """\
    automaton P {
      state x[2];
      mode a { flow { der(x) = [-0.1, 1; -2, -0.1] * x; } }
      mode b { flow { der(x) = [-0.1, 2; -1, -0.1] * x; } }
      mode c { flow { der(x) = [-1, 0.5; 0, -1] * x; } }
      mode d { flow { der(x) = [-2, 0; 0, -1] * x; } }
      initial a { x in point([0; 0]); }
    }
    automaton Q {
      mode n { }
      initial n { }
    }
    system S = P || Q;
    property unstable on S: stable_switching P {a, b};
    property stable on S: stable_switching P {c, d};
    """
    found = results(tmp_path, text)
    assert found["unstable"].verdict is Verdict.VIOLATED
    assert found["unstable"].witness["kind"] == "periodic switching"
    assert found["stable"].verdict is Verdict.PROVED
    P = np.array(found["stable"].certificate["P"])
    for A in (np.array([[-1, 0.5], [0, -1]]), np.array([[-2, 0], [0, -1.0]])):
        assert max(np.linalg.eigvalsh(A.T @ P + P @ A)) < 0


def test_dwell_time_for_stable_modes():
    certificate = lmi.dwell_time([A1, A2])
    assert certificate.verified and certificate.values["dwell_time_s"] > 0


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 4), st.integers(0, 10**6))
def test_ellipsoid_bound_is_never_below_the_worst_case(n, seed):
    """Soundness: the certified bound on x_0 is at least the peak that the worst-case
    bang-bang disturbance reaches (computed independently by fine simulation)."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    A = M - (max(np.linalg.eigvals(M).real) + rng.uniform(0.3, 2.0)) * np.eye(n)
    E = rng.normal(size=(n, 2))
    h = rng.uniform(0.1, 1.0, size=2)
    a = np.eye(n)[0]
    certificate = lmi.invariant_ellipsoid(A, E, h, a[None, :], [1.0])
    if not certificate.verified:
        return  # no certificate: nothing claimed
    dt, T = 0.002, 15.0
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n], aug[:n, n:] = A * dt, E * dt
    step = expm(aug)
    Phi, Gamma = step[:n, :n], step[:n, n:]
    row, peak = a.copy(), 0.0
    for _ in range(int(T / dt)):
        peak += np.abs(row @ Gamma) @ h
        row = row @ Phi
    assert certificate.matrices["reach"][0] >= peak * (1 - 1e-6)


def test_the_papers_design_figures():
    data = tomllib.loads((ROOT / "specs" / "helicopter" / "plant.toml").read_text())
    A1_, B1, E1, C12, D12, F1 = (np.array(data[k]) for k in ("A1", "B1", "E1", "C12", "D12",
                                                              "F1"))
    g = gamma_star(A1_, B1, E1, C12, D12)
    assert f"{g:.3g}" == "1.63"                    # heli_model.md: 1.6306
    norm = hinf_norm(A1_ + B1 @ F1, E1, C12 + D12 @ F1, np.zeros((5, 1)))
    assert f"{norm:.4g}" == "1.636"                # heli_model.md: 1.6357
    ours = design(A1_, B1, E1, C12, D12, g + 0.01)
    assert ours.closed_loop_norm < g + 0.01
    assert np.max(np.abs(ours.F - F1)) < 0.01      # close to the paper's F1
    assert np.max(np.abs(ours.F - np.array(data["F1_resynth"]))) < 2e-4
    A2_, B2, E2, C22, D22 = (np.array(data[k]) for k in ("A2", "B2", "E2", "C22", "D22"))
    assert f"{gamma_star(A2_, B2, E2, C22, D22):.3g}" == "0.471"


def test_case_study_json_has_solver_and_margins(specs_dir):
    out = subprocess.run([sys.executable, "-m", "hhv", "check", "--format", "json",
                          specs_dir / "closed_loop.hhv"], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    results_ = {r["property"]: r for r in json.loads(out.stdout)["results"]}
    assert results_["T1_norm"]["verdict"] == "proved"
    assert results_["T1_norm"]["certificate"]["solver"]["name"] == "clarabel"
    assert results_["T1_norm"]["certificate"]["hamiltonian_norm"] == pytest.approx(1.6357,
                                                                                 abs=1e-4)
    for name in ("hover_in_wind", "velocity_hold", "position_hold"):
        result = results_[name]
        assert result["verdict"] == "proved" and result["margin"] > 0
        for entry in result["certificate"]["constraints"]:
            assert entry["margin"] > 0 and entry["bound"] < entry["limit"]
            assert entry["solver"]["status"] == "optimal" and entry["solver"]["numpy_check"]
    assert "linearised" in results_["position_hold"]["method"]


def test_the_two_sides_of_abs_share_one_ellipsoid(specs_dir, monkeypatch):
    """The bounded properties of closed_loop.hhv are abs(.) constraints, two rows each:
    one search for an ellipsoid per constraint, not per row. (The key of -a held -0.0
    where a has 0.0, so each side ran its own: twice the searches and the time, and two
    ellipsoids that one CPU's rounding made differ by 15 %: an audit of 2026-12-22.)"""
    calls = []
    search = lmi.invariant_ellipsoid

    def counted(*args, **kwargs):
        calls.append(args[3])
        return search(*args, **kwargs)

    monkeypatch.setattr(lmi, "invariant_ellipsoid", counted)
    rows = sum(len(r.certificate["constraints"]) for r in check_file(
        specs_dir / "closed_loop.hhv") if r.certificate and "constraints" in r.certificate)
    assert rows >= 10 and len(calls) * 2 == rows


def test_findings(tmp_path):
    root = ROOT
    found = {r.property: r for f in ("hover_yaw_rate.hhv", "vc_pc_switching.hhv")
             for r in check_file(root / "docs" / "examples" / f, import_root=root)}
    yaw = found["hover_yaw_rate"]
    assert yaw.verdict is Verdict.VIOLATED and yaw.witness["value"] > np.deg2rad(15)
    # replay the wind on the spec's own vc flow, with an ODE solver
    from hhv.lang.loader import load
    from hhv.model.expr import evaluate

    flow = load(root / "specs" / "helicopter" / "mission.hhv").automaton(
        "Regulation").modes["vc"].flows["x_in"].rhs
    segments, state = yaw.witness["disturbance"], np.array(yaw.witness["initial_state"])
    t = 0.0
    for k, segment in enumerate(segments):
        end = segments[k + 1]["from_s"] if k + 1 < len(segments) else yaw.witness["time_s"]
        wind = np.array(segment["w"])
        state = solve_ivp(lambda _t, x, wind=wind: evaluate(flow, {
            "x_in": x, "r": np.zeros(4), "w": wind}).ravel(), (t, end), state, rtol=1e-10,
            atol=1e-12).y[:, -1]
        t = end
    assert abs(state[9]) > np.deg2rad(15)          # wz
    assert found["vc_pc_switching"].verdict is Verdict.VIOLATED
    assert found["vc_pc_switching"].witness["mode"] == "vc"


@pytest.mark.parametrize("text, code, line", [
    ("property p on S: bounded P.m given { v = 1; } P.x < 1;\n", "HHV010", 12),
    ("property p on S: bounded P.m P.x < 1 or P.x > 2;\n", "HHV039", 12),
    ("property p on S: bounded P.q P.x < 1;\n", "HHV013", 12),
    ("property p on S: hinf P.m from v to P.x below 1;\n", "HHV010", 12),
    ("property p on S: hinf P.m from w to P.x below -1;\n", "HHV036", 12),
    ("property p on S: bounded m P.x < 1;\n", "HHV027", 12),
    ("property p on S: stable_switching R {m};\n", "HHV028", 12),
])
def test_bad_loop_properties(tmp_path, text, code, line):
    from hhv.errors import SpecError
    from hhv.lang.loader import load

    base = (SCALAR % dict(a=1, b=1, h=1, limit=1, gamma=2)).split("property")[0]
    path = tmp_path / "bad.hhv"
    path.write_text(base + text)
    with pytest.raises(SpecError) as info:
        load(path)
    found = info.value.diagnostics[0]
    assert found.code.value == code and found.span.line == line, found


def test_bounded_equality_is_not_proved_nor_refuted_at_rest(tmp_path):
    """With no disturbance x stays at its equilibrium 0: x == 0 and x <= 0 hold there, but
    no ellipsoid proves them; neither may be reported violated."""
    text = (SCALAR % dict(a=1, b=1, h=0, limit=1, gamma=2)).split("property")[0]
    text += ("property eq on S: bounded P.m P.x == 0;\n"
             "property le on S: bounded P.m P.x <= 0;\n")
    found = results(tmp_path, text)
    for name in ("eq", "le"):
        assert found[name].verdict is Verdict.UNKNOWN, found[name].message


def test_the_equilibrium_of_an_ill_conditioned_loop_is_exact(tmp_path):
    """x.a' = -x.a + 1 + w reads only x.a, so x.a stays within 1 +- 0.1; the other
    states integrate it through poles at -1e-7 and -1e-9, and a double-precision solve
    of the whole loop put x.a's equilibrium at 5.16 (found by an audit: both properties
    were proved). The equilibrium is solved in 50 digits: x.a = 1 there, and both
    fail at it."""
    path = tmp_path / "stiff_equilibrium.hhv"
    path.write_text("""\
automaton P {
  state x (a, b, c, d);
  input disturbance w in box(-0.1, 0.1);
  mode m {
    flow {
      der(x.a) = -x.a + 1 + w;
      der(x.b) = -19 * x.a - 0.1 * x.b + 86 * x.c - 100 * x.d;
      der(x.c) = -17 * x.a - 1e-7 * x.c - 53 * x.d - 6;
      der(x.d) = -13 * x.a - 1e-9 * x.d - 8;
    }
  }
  initial m { x in point([1; 0; 0; 0]); }
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property high on S: bounded P.m P.x.a > 3;
property band on S: bounded P.m abs(P.x.a - 5) < 1;
property near on S: bounded P.m abs(P.x.a - 1) < 0.2;
""")
    results = {r.property.split(".")[-1]: r for r in check_file(path)}
    assert results["high"].verdict is Verdict.VIOLATED, results["high"].message
    assert results["band"].verdict is Verdict.VIOLATED, results["band"].message
    assert results["near"].verdict is Verdict.PROVED, results["near"].message
    assert results["near"].certificate["equilibrium"][0] == pytest.approx(1.0, abs=1e-12)


def test_a_disturbance_that_does_not_reach_the_output_has_norm_zero(tmp_path):
    """d drives x1 only and the output is x2: the transfer is zero (the Hamiltonian's
    bisection once started at gamma = 1e-12 and failed on infinities)."""
    path = tmp_path / "zero_transfer.hhv"
    path.write_text("""\
automaton P {
  state x (x1, x2);
  input disturbance d in box(-1, 1);
  mode m { flow { der(x.x1) = -x.x1 + d; der(x.x2) = -2 * x.x2; } }
  initial m { x in point([0; 0]); }
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property z on S: hinf P.m from d to P.x.x2 below 0.5;
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.PROVED, result.message


def test_a_mode_that_rounding_puts_on_the_axis_is_not_a_counterexample(tmp_path):
    """A Jordan block of size 3 at -4.6e-6 in other coordinates (an audit of 2026-12-22):
    every eigenvalue has Re < 0 (Routh-Hurwitz in exact rationals on these decimals: at
    most -1.03e-6), but numpy's eigenvalues of the defective matrix move by about
    (u ||A||)^(1/3), one to Re = +2.0e-6, and `stay in m1` was reported as a diverging
    signal. The eigenvectors are nearly dependent, so the Bauer-Fike discs reach across
    the axis and the verdict is unknown. A zero column (a state that moves nothing) is
    the eigenvalue 0 exactly, and still a counterexample."""
    A = ("[-1.148720454241523, 1.524364617853931, 1.3932805690521266; "
         "-0.34688537557813187, -1.4777052872206804, -1.0633982944547231; "
         "-0.9148129066028972, 3.194696726395046, 2.626412035958438]")
    text = f"""
    automaton P {{
      state x[3];
      mode m1 {{ flow {{ der(x) = {A} * x; }} }}
      mode m2 {{ flow {{ der(x) = {A} * x; }} }}
      mode z {{ flow {{ der(x) = [-1, 0, 0; 0, -1, 0; 1, 0, 0] * x; }} }}
      initial m1 {{ x in point([1; 0; 0]); }}
    }}
    automaton Q {{
      mode n {{ }}
      initial n {{ }}
    }}
    system S = P || Q;
    property near on S: stable_switching P {{m1, m2}};
    property integrator on S: stable_switching P {{m1, z}};
    """
    found = results(tmp_path, text)
    assert max(np.linalg.eigvals(np.array(eval(A.replace(";", "],[").join("[]"))))
               .real) > 0                      # what misled the check
    assert found["near"].verdict is Verdict.UNKNOWN
    assert "rounding may have moved" in found["near"].message
    assert found["integrator"].verdict is Verdict.VIOLATED
    assert found["integrator"].witness["mode"] == "z"


def test_a_bounded_witness_passes_its_limit_beyond_the_rounding_of_its_terms(tmp_path):
    """x1' = -x1 + 3e12 w and x2' = -x2 + (3e12 + 1) w from rest: d = x2 - x1 obeys
    d' = -d + w exactly, so d < 1 for all time. The bang-bang run cancels states of 3e12
    in floats, and d < 1.0001 was refuted by a run whose computed d was 1.0303, exactly
    0.99946 (an audit of 2026-12-22). A witness must now pass its limit by 1e-6 of the
    size of its terms. The same loop at gain 3 keeps its true refutation of d < 0.998."""
    text = """
    automaton P {
      state x (x1, x2);
      input disturbance w in box(-1, 1);
      mode m { flow { der(x.x1) = -x.x1 + %s * w; der(x.x2) = -x.x2 + (%s + 1) * w; } }
      initial m { x in point([0; 0]); }
    }
    automaton Q { mode n { } initial n { } }
    system S = P || Q;
    property d on S: bounded P.m P.x.x2 - P.x.x1 < %s;
    """
    found = results(tmp_path, text % ("3000000000000", "3000000000000", "1.0001"))
    assert found["d"].verdict is not Verdict.VIOLATED, found["d"].message
    found = results(tmp_path, text % ("3", "3", "0.998"))
    assert found["d"].verdict is Verdict.VIOLATED
    assert found["d"].witness["value"] >= 0.998


DISK = """\
automaton P {
  state x;
  input disturbance d (d1, d2) in SET;
  mode m { flow { der(x) = -x + d.d1 + d.d2; } }
  initial m { x in point(0); }
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property b on S: bounded P.m abs(P.x) < LIMIT;
"""


@pytest.mark.parametrize("region, limit", [("ellipsoid([0; 0], eye(2))", "1.7"),
                                           ("zonotope([0; 0], [0.5, 0.5; 0.5, -0.5])", "1.5")],
                         ids=["disk", "rotated zonotope"])
def test_a_bounded_worst_case_stays_in_the_disturbance_set(tmp_path, region, limit):
    """x' = -x + d1 + d2: sup |x| = sup over the set of |d1 + d2| (sqrt 2 on the unit disk,
    1 on the zonotope), below the limits. The worst case was built from the set's box
    (w = (1, 1), outside both sets) and refuted both (an audit of 2026-12-22); it now
    takes each set's support vector, and no run of the model crosses the limit."""
    path = tmp_path / "disk.hhv"
    path.write_text(DISK.replace("SET", region).replace("LIMIT", limit))
    (result,) = check_file(path)
    assert result.verdict is not Verdict.VIOLATED, result.message


NEARLY_SINGULAR = """\
automaton P {
  state x1;
  state x2;
  input disturbance d in box(-1, 1);
  mode m { flow { der(x1) = -0.3 * x1 + 0.7 * x2; der(x2) = 0.9 * x1 - A22 * x2 + d; } }
  initial m { x1 in point(0); x2 in point(0); }
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property h on S: hinf P.m from d to P.x1 below GAMMA;
"""


@pytest.mark.parametrize("a22, gamma", [("2.1000002857142857", "8166666.67"),
                                        ("2.100000001", "2333334000")],
                         ids=["rounding", "overflow"])
def test_a_nearly_singular_loops_hinf_is_not_refuted_by_rounding(tmp_path, a22, gamma):
    """G(s) = 0.7 / (s^2 + (0.3 + a22) s + det), det = 0.3 a22 - 0.63 nearly 0: the norm is
    G(0) = 0.7 / det. With a22 = 2.1000002857142857 it is exactly 8166666.66832 (rational
    arithmetic on the doubles, an audit of 2026-12-22), below gamma, but the solve at 0
    rad/s gave 8166666.67096 and the property was violated; with a22 = 2.100000001 the
    Hamiltonian bisection doubled its bound into an OverflowError (an internal error).
    Neither is violated now, and neither is an error."""
    path = tmp_path / "singular.hhv"
    path.write_text(NEARLY_SINGULAR.replace("A22", a22).replace("GAMMA", gamma))
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN, result.message


@pytest.mark.parametrize("prop", ["stable_switching Q {n}", "hinf Q.n from w to P.x below 5",
                                  "bounded Q.n P.x <= 5"])
def test_a_loop_property_of_a_component_without_states_is_an_error(tmp_path, prop):
    """It crashed (LinAlgError on a 0 x 0 matrix, exit 4) for stable_switching."""
    from hhv.errors import Code, SpecError
    from hhv.lang.loader import load

    path = tmp_path / "loop.hhv"
    automata = SCALAR.split("system S")[0] % {"h": 1, "a": 1, "b": 1}
    path.write_text(automata + f"system S = P || Q;\nproperty p on S: {prop};\n")
    with pytest.raises(SpecError) as error:
        load(path)
    (diagnostic,) = error.value.diagnostics
    assert diagnostic.code == Code.BAD_TEMPORAL and "'Q' has no continuous state" in \
        diagnostic.message
