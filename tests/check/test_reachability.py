"""`always` by hybrid reachability on a linear product: a thermostat with a disturbance,
against simulations; and the honest unknown on the helicopter mission (Omega)."""

import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hhv.check.runner import ANALYSES, check_file
from hhv.check.verdict import Verdict
from hhv.check.witness import row_key, same_row

ROOM = """\
automaton Heater {
  state x;
  input disturbance d in box(-0.05, 0.05);
  mode on  { flow { der(x) = -x + 2 + d; } inv { x <= 1.5; } }
  mode off { flow { der(x) = -x + d; } inv { x >= 0.5; } }
  initial on { x in box(0.6, 0.7); }
  edge on -> off when x >= 1.5;
  edge off -> on when x <= 0.5;
}
automaton Clock {
  state t;
  mode run { flow { der(t) = 1; } }
  initial run { t in point(0); }
}
system Room = Heater || Clock;
property warm on Room: always Heater.x < 1.6 and Heater.x > 0.4
    with { horizon = 10 [s]; step = 0.01 [s]; };
property tight on Room: always Heater.x < 1.45 with { horizon = 10 [s]; };
property open on Room: always Heater.x < 2;
"""


def _room_runs(rng, runs: int, horizon: float = 10.0):
    """Simulated runs of ROOM's heater with random piecewise-constant disturbances
    (d in [-0.05, 0.05], held 0.5 s): for each simulated segment, (on, its x values)."""
    for _ in range(runs):
        x, t, on = rng.uniform(0.6, 0.7), 0.0, True
        while t < horizon:
            d = rng.uniform(-0.05, 0.05)
            level = 1.5 if on else 0.5

            def event(_t, y, level=level):
                return y[0] - level
            event.terminal = True
            span = (t, min(horizon, t + 0.5))
            sol = solve_ivp(lambda _t, y, d=d, on=on: -y + (2 if on else 0) + d, span, [x],
                            events=event, max_step=0.01, rtol=1e-10, atol=1e-12)
            yield on, sol.y[0]
            x, t = sol.y[0, -1], sol.t[-1]
            if sol.status == 1:
                on = not on


def test_thermostat(tmp_path):
    path = tmp_path / "room.hhv"
    path.write_text(textwrap.dedent(ROOM))
    found = {r.property: r for r in check_file(path)}
    warm = found["warm"]
    assert warm.verdict is Verdict.PROVED and warm.method.startswith("hybrid reachability")
    assert warm.certificate["complete"] and warm.certificate["modes_reached"] == [
        "(off, run)", "(on, run)"]
    upper, lower = (e["bound"] for e in warm.certificate["constraints"])
    assert upper >= 1.5 and -lower <= 0.5        # the invariants are reached
    # simulations with random disturbance signals stay inside the proved bounds
    for _on, x in _room_runs(np.random.default_rng(3), 5):
        assert np.all(x <= upper + 1e-9) and np.all(x >= -lower - 1e-9)
    # the heater stays on until x = 1.5 > 1.45: a simulated run shows it
    tight = found["tight"]
    assert tight.verdict is Verdict.VIOLATED and tight.witness["mode"] == "(on, run)"
    x0 = tight.witness["initial_state"][0]
    t_hit = tight.witness["time_s"]
    # x' = -x + 2 + d with d = 0.05 xi: from x0 the value 1.45 needs d's sign right
    d = 0.05 * tight.witness["disturbance"][0]["xi"][0]
    assert abs((2 + d) + (x0 - 2 - d) * np.exp(-t_hit) - 1.45) < 1e-5
    assert found["open"].verdict is Verdict.UNKNOWN and "horizon" in found["open"].message


MODAL = ROOM.split("property warm")[0] + """\
// x rises from 0.5 to 1.5 in on and falls back in off
property range on Room: always (Heater in on implies Heater.x > 0.4)
    and (Heater in off implies Heater.x < 1.6) with { horizon = 5 [s]; step = 0.01 [s]; };
property falling on Room: always Heater in off implies Heater.x > 0.55
    with { horizon = 5 [s]; step = 0.01 [s]; };
property start on Room: always Heater in on implies Heater.x > 0.55
    with { horizon = 5 [s]; step = 0.01 [s]; };
property nowhere on Room: always (Heater in on and Heater in off implies Heater.x < 0)
    with { horizon = 5 [s]; };
property mixed on Room: always (Heater in on or Heater.x < 0 or Heater.x > 9)
    with { horizon = 5 [s]; };
"""


def test_a_row_required_in_some_modes_only(tmp_path):
    """``M implies C``: C is bounded over the sets of the modes where M holds, and a
    witness must break it there: x = 0.5 ends off, and starts on after the jump."""
    path = tmp_path / "modal.hhv"
    path.write_text(MODAL)
    found = {r.property: r for r in check_file(path)}
    proved = found["range"]
    assert proved.verdict is Verdict.PROVED, proved.message
    low, high = proved.certificate["constraints"]
    assert low["constraint"] == "Heater.x > 0.4 where Heater in on"
    assert low["mode"] == "(on, run)" and high["mode"] == "(off, run)"
    assert -low["bound"] <= 0.5 and high["bound"] >= 1.5   # the two switching points
    # independently: simulated runs keep each mode's proved bound in that mode
    for on, x in _room_runs(np.random.default_rng(4), 5, horizon=5.0):
        if on:
            assert np.all(-x <= low["bound"] + 1e-9)
        else:
            assert np.all(x <= high["bound"] + 1e-9)
    # -x crosses -0.55 in off; on is entered at x = 0.5, already past it
    for name, mode, value in (("falling", "(off, run)", -0.55), ("start", "(on, run)", -0.5)):
        witness = found[name].witness
        assert found[name].verdict is Verdict.VIOLATED and witness["mode"] == mode
        assert abs(witness["value"] - value) < 1e-5     # past the limit by WITNESS_TOL
    nowhere = found["nowhere"]    # no product mode has both: nothing to check
    assert nowhere.verdict is Verdict.PROVED and "no reachable set" in nowhere.message
    assert found["mixed"].verdict is Verdict.UNKNOWN
    assert "mode formula" in found["mixed"].message


def test_mission_is_unknown_with_the_reason(specs_dir):
    """The small-angle model's sets stay below the flapping limits (the lead-in of each
    visit; in Emergency, which every task enters on a Fault, the bounds of the union of
    the entering sets rather than their interval hull), so the enclosure's rounds run,
    and they do not close: the heading is not held, and the message names it."""
    found = {r.property: r for r in check_file(specs_dir / "mission.hhv")}
    result = found["flapping"]
    assert result.verdict is Verdict.UNKNOWN
    assert "did not close" in result.message and "Regulation.x_out.psi in" in result.message
    assert "(in (PathZ_s, PathZ_p, pc), past 10 times the assumed)" in result.message
    assert "`linearised` checks the small-angle model instead" in result.message
    rows = result.certificate["small_angle_model"]["constraints"]   # labelled as such
    assert len(rows) == 4 and max(r["bound"] for r in rows) < 0.25


GROWING = """\
automaton A {
  state y [rad];
  input disturbance d in box(-0.01, 0.01);
  mode m { flow { der(y) = 0.5 * sin(y) + d; } }
  initial m { y in box(-0.1, 0.1); }
}
automaton B {
  mode n { }
  initial n { }
}
system S = A || B;
property bounded on S: always abs(A.y) < 4 with { horizon = 10 [s]; step = 0.01 [s]; };
"""


def test_an_enclosure_that_does_not_close_is_unknown(tmp_path):
    """y' = sin(y)/2 + d drifts away from 0 towards pi (below 4, truly). Round 0's
    sets (sin(y) at 0) keep y within 0.2, but each round's remainder widens the range
    of y: the rounds stop, and the verdict is unknown with the argument that grew."""
    path = tmp_path / "growing.hhv"
    path.write_text(GROWING)
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN
    assert "did not close" in result.message and "is A.y in" in result.message


TURNING = """\
automaton A {
  state psi [rad];
  state v [m/s];
  state p [m];
  input disturbance d in box(-0.2, 0.2);
  mode m { flow { der(psi) = d; der(v) = 1; der(p) = v * sin(psi); } }
  initial m { psi in point(0); v in point(0); p in point(0); }
}
automaton B {
  mode n { }
  initial n { }
}
system S = A || B;
property stays on S: always A.p > -5 [m] with { horizon = 5 [s]; step = 0.01 [s];%s };
"""


@pytest.mark.parametrize("rounds", [0, 20])
def test_the_local_search_finds_what_the_linear_parts_miss(tmp_path, rounds):
    """p' = v sin(psi), v = t, psi' = d in [-0.2, 0.2]: under d = -0.2, p(5) = -(sin(1)/0.04
    - 5 cos(1)/0.2) = -7.53 m, past -5. The flows' linear parts at zero have p' = 0, so
    the bang-bang disturbance (every sign +1 where a.x does not see it) and the sets with
    sin(psi) at 0 miss it, and the verdict is unknown; `falsify` linearises the flows
    along the run (at psi = 0 the sensitivity of p to psi is v) and finds it. The witness
    is replayed here on the spec's own flow, by its closed form for piecewise-constant d."""
    path = tmp_path / "turning.hhv"
    path.write_text(TURNING % ("" if not rounds else f" falsify = {rounds};"))
    (result,) = check_file(path)
    if not rounds:
        assert result.verdict is Verdict.UNKNOWN
        return
    assert result.verdict is Verdict.VIOLATED
    witness = result.witness
    segments = witness["disturbance"]
    ends = [s["from_s"] for s in segments[1:]] + [witness["time_s"]]
    y = np.zeros(3)
    for segment, end in zip(segments, ends):
        d = 0.2 * segment["xi"][0]
        solution = solve_ivp(lambda _t, y, d=d: [d, 1.0, y[1] * np.sin(y[0])],
                             (segment["from_s"], end), y, rtol=1e-11, atol=1e-12)
        y = solution.y[:, -1]
    assert y[2] <= -5 + 1e-6
    assert witness["time_s"] <= 5


def test_the_local_search_stops_where_its_program_sees_nothing_better(tmp_path,
                                                                      monkeypatch):
    """The lowest p(5) is -(sin(1)/0.04 - 5 cos(1)/0.2) = -7.529 m (psi = -0.2 t, sin
    increasing on [-1, 0]), so no run passes -7.6; the search reaches d = -0.2 in its
    first rounds, and from there its program expects nothing better in any box. It used
    to halve its box down to 1e-3 anyway: 12 programs where 3 see the optimum. The
    report gives that run, 0.071 m from the limit."""
    from hhv.check import witness
    programs = []
    near = witness._Program.near

    def counted(self, centre, radius):
        programs.append(radius)
        return near(self, centre, radius)

    monkeypatch.setattr(witness._Program, "near", counted)
    path = tmp_path / "turning.hhv"
    path.write_text((TURNING % " falsify = 20;").replace("A.p > -5 [m]", "A.p > -7.6 [m]"))
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN
    assert "nor by 1 local search of up to 20 rounds" in result.message
    assert 0 < len(programs) <= 4, programs
    lowest = np.sin(1) / 0.04 - 5 * np.cos(1) / 0.2
    (run,) = result.certificate["local_search"]["nearest_runs"]
    assert run["value"] == pytest.approx(lowest, abs=1e-4) and run["time_s"] == 5
    assert f"comes within {7.6 - run['value']:.4g} of the limit" in result.message


ROTATION = """\
automaton A {
  state x [m];
  state y [m];
  mode m { flow { der(x) = y * 1 [1/s]; der(y) = -x * 1 [1/s]; } }
  initial m { x in box(0.9, 1.1); y in box(-0.1, 0.1); }
}
automaton B {
  mode n { }
  initial n { }
}
system S = A || B;
property stays on S: always A.x + A.y < 1.21 [m] with { horizon = 3 [s]; step = 0.5 [s];%s };
"""


@pytest.mark.parametrize("option", ["", " falsify = 3;"])
def test_no_local_search_is_offered_without_a_disturbance(tmp_path, option):
    """A rotation from a box: x + y peaks at 1.2 m at t = 0 (x + y = a cos t + b sin t with
    b = y0 - x0 < 0), under the limit 1.21, but the sets over the first 0.5 s step pass it,
    so the verdict is unknown. With no disturbance the local search has nothing to vary:
    the message says so rather than suggesting `falsify` or claiming a search ran."""
    path = tmp_path / "rotation.hhv"
    path.write_text(ROTATION % option)
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN
    assert "the model has no disturbance, so no local search can vary one" in result.message
    assert "falsify = N" not in result.message and "nor by" not in result.message


OFFSET = """\
automaton P {
  state x (a, b, z);
  mode m { flow { der(x.a) = x.b; der(x.b) = -(x.a - x.z); der(x.z) = 0; } }
  initial m { x in point([%s; 0; %s]); }
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property holds on S: always P.x.a + P.x.b - P.x.z <= 1.4138 with { horizon = 10; step = 0.001; };
property misses on S: never P.x.a + P.x.b - P.x.z >= 1.4138 with { horizon = 10; step = 0.001; };
"""


@pytest.mark.parametrize("offset", [0, 10**10])
def test_the_rounding_of_large_states_is_allowed_for(tmp_path, offset):
    """An oscillator about the constant state z: a - z = cos t, b = -sin t, so
    a + b - z = sqrt(2) cos(t + pi/4) reaches sqrt(2) = 1.41421 at t = 7 pi/4, past 1.4138:
    both properties are false. About z = 1e10 the sets' bound came out 1.41329 (the
    rounding of products of states of 1e10, 1e-6 each over 10^4 steps, is not enclosed),
    and both were proved (an audit of 2026-12-22). Now the sets carry that rounding
    (their bound is 1.73) and the allowance for it is 0.67: both are unknown, and the
    message says that rounding is why. About z = 0 the sets' bound is
    sound (above sqrt(2)), and the same rows are not proved either; with a limit of
    1.4143, above the truth, they are."""
    path = tmp_path / "offset.hhv"
    path.write_text(OFFSET % (offset + 1, offset))
    found = {r.property: r for r in check_file(path)}
    if offset:
        for name in ("holds", "misses"):
            assert found[name].verdict is Verdict.UNKNOWN, found[name].message
            assert "floating-point rounding" in found[name].message
        row, = found["holds"].certificate["constraints"]
        assert abs(row["margin"]) < row["rounding_allowance"]
        assert row["bound"] > np.sqrt(2)
        return
    assert found["holds"].verdict is not Verdict.PROVED
    assert found["misses"].verdict is not Verdict.PROVED
    path.write_text((OFFSET % (1, 0)).replace("1.4138", "1.4143"))
    found = {r.property: r for r in check_file(path)}
    assert found["holds"].verdict is Verdict.PROVED and found["misses"].verdict is Verdict.PROVED
    row, = found["holds"].certificate["constraints"]
    assert row["rounding_allowance"] < 1e-8


RESET = """\
automaton P {
  state x (a, b, c, t);
  mode m1 { flow { der(x.a) = 0; der(x.b) = 0; der(x.c) = 0; der(x.t) = 1; } inv { x.t <= 1; } }
  mode m2 { flow { der(x.a) = 0; der(x.b) = 0; der(x.c) = 0; der(x.t) = 1; } }
  initial m1 { x in point([1.000000000931322574615478515625; 1; 1000000; 0]); }
  edge m1 -> m2 when x.t >= 1 reset { x.c := %s * x.a - %s * x.b; };
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property low on S: always P.x.c >= %s with { horizon = 2; step = 0.01; };
"""


@pytest.mark.parametrize("gain, limit, proved", [("1000000000000000", "931322.6", False),
                                                 ("1", "-1", True)])
def test_the_rounding_of_a_reset_is_allowed_for(tmp_path, gain, limit, proved):
    """a = 1 + 2^-30 and b = 1, exact, and c := 1e15 a - 1e15 b at t = 1: exactly
    1e15 2^-30 = 931322.5746, below 931322.6, but the reset computed in floats gives
    931322.625, and `c >= 931322.6` was proved with margin 0.025 (an audit of
    2026-12-22): the allowance scaled with the states (1e6), not with the reset's terms
    (1e15). With gain 1 (c = 2^-30 >= -1) the allowance is small and the proof stands."""
    path = tmp_path / "reset.hhv"
    path.write_text(RESET % (gain, gain, limit))
    (result,) = check_file(path)
    assert (result.verdict is Verdict.PROVED) is proved, result.message
    if not proved:
        assert "floating-point rounding" in result.message


NON_NORMAL_RESETS = """\
automaton A {
  state x (c0,c1,c2,c3,c4,c5,c6);
  state t;
  mode m { flow { der(x) = 0; der(t) = 1; } inv { t <= 1; } }
  initial m { x in point([1; -1; 1; 0; 0; 0; 0]); t in point(0); }
  edge m -> m when t >= 1 reset { x := [5.02592563629150390625, 4, 0, 0, 0, 0, 0; -4, 1.02592563629150390625, 4, 0, 0, 0, 0; 0, 0, 1.02592563629150390625, 4, 0, 0, 0; 0, 0, 0, 1.02592563629150390625, 4, 0, 0; 0, 0, 0, 0, 1.02592563629150390625, 4, 0; 0, 0, 0, 0, 0, 1.02592563629150390625, 4; -4, -4, 0, 4, 4, 0, -2.97407436370849609375] * x; t := 0; };
}
automaton C {
  state k;
  mode r { flow { der(k) = 1; } }
  initial r { k in point(0); }
}
system S = A || C;
property p on S: always A.x.c0 <= 1.8962562906842108656491063811699859797954559326171875 with { horizon = 25.5; step = 0.5; };
"""


def test_rounding_amplified_by_non_normal_resets_is_allowed_for(tmp_path):
    """x := M x at every second, 25 times, with M = T J T^-1 (J a Jordan-type block at
    lambda = 1.02592563629150390625, every literal an exact double) from x0 = T e1, an
    eigenvector: exactly x_j = lambda^j x0, and c0 reaches lambda^25 = 1.8962563907,
    1e-7 above the limit (exact rational iteration, a third audit of 2026-12-22). But
    ||M^25|| = 4.5e9 amplifies the rounding of the early products: the sets' bound came
    out 1.44e-7 below the truth, 75 times the allowance (which counts the states' size,
    not the growth), and the property was proved. Now each reset's rounding is a box
    that the later resets map (hhv.reach.rounding)."""
    path = tmp_path / "resets.hhv"
    path.write_text(NON_NORMAL_RESETS)
    (result,) = check_file(path)
    assert result.verdict is not Verdict.PROVED


CLOCK_ROW_RESETS = {
    "amplified": """\
automaton P {
  state x (a, b, p, q, t);
  mode m1 { flow { der(x.a) = 0; der(x.b) = 0; der(x.p) = 0; der(x.q) = 0; der(x.t) = 1; } inv { x.t <= 1; } }
  mode m2 { flow { der(x.a) = 0; der(x.b) = 0; der(x.p) = x.p; der(x.q) = -x.p; der(x.t) = 1; } inv { x.p + x.q <= 10; } }
  initial m1 { x in point([1.0000000000000015543122344752191565930843353271484375; 1; 0; 0; 0]); }
  edge m1 -> m2 when x.t >= 1 reset { x.p := 1000000000000000 * x.a - 1000000000000000 * x.b; };
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property p_up on S: always P.x.p <= 5070000 with { horizon = 16; step = 0.05; };
""",
    "clock": """\
automaton P {
  state x (a, b, y, t);
  mode m1 { flow { der(x.a) = 0; der(x.b) = 0; der(x.y) = 0; der(x.t) = 1; } inv { x.t <= 1; } }
  mode m2 { flow { der(x.a) = 0; der(x.b) = 0; der(x.y) = 1000000; der(x.t) = 1; } inv { x.t <= 5; } }
  initial m1 { x in point([1.0000000000000011102230246251565404236316680908203125; 1; 0; 0]); }
  edge m1 -> m2 when x.t >= 1 reset { x.t := 1000000000000000 * x.a - 1000000000000000 * x.b; };
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property y_up on S: always P.x.y <= 3880000 with { horizon = 10; step = 0.05; };
property y_never on S: never P.x.y >= 3880000 with { horizon = 10; step = 0.05; };
""",
}


@pytest.mark.parametrize("case", ["amplified", "clock"])
def test_the_rounding_of_a_reset_on_a_clock_rows_components_is_carried(tmp_path, case):
    """A reset 1e15 a - 1e15 b with a = 1 + k 2^-52 (exact decimals) and b = 1 rounds:
    exactly 1.5543 (k = 7) and 1.1102 (k = 5), computed 1.5 and 1.125. "amplified": the
    value goes to p, and der(p) = p, der(q) = -p, with the invariant p + q <= 10 (a
    clock row: p + q is constant) in the target: p reaches 1.5543 e^15 = 5081073.7, above
    5070000. "clock": the value goes to the clock t, the target lasts until t = 5 and y
    grows at 1e6 /s from 0 there: y reaches 1e6 (5 - 1.1102) = 3889777, above 3880000. A
    fourth audit of 2026-12-22 found both proved: the reset's rounding was not carried on
    the components of the target's clock rows. Now it is, and the rows are clock rows no
    more; the verdicts are unknown."""
    path = tmp_path / "clock_rows.hhv"
    path.write_text(CLOCK_ROW_RESETS[case])
    for result in check_file(path):
        assert result.verdict is not Verdict.PROVED, result.message


STIFF_EQUILIBRIUM = """\
automaton P {
  state x (p, q, z, t, y);
  mode m1 { flow { der(x.p) = -4096 * x.p - 36864 * x.q - 12288 * x.z + 34359738368;
                   der(x.q) = -512 * x.q - 1152 * x.z + 536870912;
                   der(x.z) = 0; der(x.t) = 1; der(x.y) = 0; } inv { x.t <= 2; } }
  mode m2 { flow { der(x.p) = 0; der(x.q) = 0; der(x.z) = 0; der(x.t) = 1; der(x.y) = 0; } }
  initial m1 { x in point([-1048576; 1048576; 0; 0; 0]); }
  edge m1 -> m2 when x.t >= 2;
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property z_low on S: always (P in m2 implies P.x.z <= -0.000001) with { horizon = 3; step = 0.1; };
property z_never on S: never P in m2 and P.x.z >= -0.000001 with { horizon = 3; step = 0.1; };
property z_eventually on S: eventually P.x.z <= -0.000001 within 3 with { step = 0.1; };
property pq_sum on S: always (P in m2 implies P.x.p + P.x.q <= -0.00001) with { horizon = 3; step = 0.1; };
"""


def test_a_constant_beside_a_stiff_block_stays_constant(tmp_path):
    """(p, q) at the exact equilibrium (-2^20, 2^20) of a stiff flow (inputs of 2^35 and
    2^29), z constant 0, and a clock that ends m1 at t = 2: exactly p + q = 0 and z = 0
    throughout. The exponential of the Van Loan block left 2.6e-7 per step on z's row
    (A's row is zero there, so no rounding was carried), which the stiff row of p turned
    into 7e-5 on p + q at the jump: `z <= -1e-6` and `p + q <= -1e-5` in m2 were proved,
    and `never z >= -1e-6` in m2 and `eventually z <= -1e-6` too (a fifth audit of
    2026-12-22). A row where A is zero is now exactly e_i, delta u_i."""
    path = tmp_path / "stiff.hhv"
    path.write_text(STIFF_EQUILIBRIUM)
    for result in check_file(path):
        assert result.verdict is not Verdict.PROVED, (result.property, result.message)


def _stacked_flow(flows: dict, layout, values: dict, size: int) -> np.ndarray:
    """The spec's composed flows (``flows``: state name -> expression) evaluated at
    ``values`` and stacked in the order of ``layout`` ((name, dim) pairs)."""
    from hhv.model.expr import evaluate

    out, o, memo = np.zeros(size), 0, {}
    for name, dim in layout:
        if name in flows:
            out[o:o + dim] = evaluate(flows[name], values, memo)[:, 0]
        o += dim
    return out


def _replay(model, witness, at=()) -> np.ndarray:
    """The state at the witness' time, from its initial state, run and disturbance,
    integrated with solve_ivp on the spec's composed flows (evaluate()) and jumping by
    the product's own resets: nothing of the analysis (its matrices, its enclosure).
    With times ``at`` (before the witness' time), the states at those times instead,
    one per row, from the same integration."""
    from hhv.compose.product import _Context, compose, composed_flows
    from hhv.model.expr import Var, VarKind, evaluate

    system = model.system("Mission")
    product = compose(system, explain=False)
    context = _Context(system)
    layout = witness["state_layout"]
    names = {"(" + ", ".join(m) + ")": m for m in product.modes}
    bounds = {f"{c.name}.{d.name}": d.bound.interval_hull()
              for c in system.components for d in c.disturbances}

    def split(y):
        values, o = {}, 0
        for name, dim in layout:
            values[name] = y[o:o + dim]
            o += dim
        return values

    def rhs(_t, y, flows, xi):
        values, o = split(y), 0
        for name, dim in witness["disturbance_layout"]:
            values[name] = bounds[name].center + bounds[name].radius * np.asarray(
                xi[o:o + dim])
            o += dim
        return _stacked_flow(flows, layout, values, y.size)

    y = np.array(witness["initial_state"], dtype=float)
    run, segments = witness["run"], witness["disturbance"]
    at, states = np.sort(np.asarray(at, dtype=float)), []
    for k, step in enumerate(run):
        mode = names[step["mode"]]
        flows = composed_flows(system, mode)
        t0 = step["from_s"]
        t1 = run[k + 1]["from_s"] if k + 1 < len(run) else witness["time_s"]
        cuts = [d["from_s"] for d in segments[1:]] + [np.inf]
        for d, end in zip(segments, cuts):
            a, b = max(t0, d["from_s"]), min(t1, end)
            if b > a:
                inside = at[(at >= a) & (at < b)]
                solution = solve_ivp(rhs, (a, b), y, args=(flows, d["xi"]), method="DOP853",
                                     t_eval=np.append(inside, b), rtol=1e-10, atol=1e-12)
                states.extend(solution.y[:, :-1].T)
                y = solution.y[:, -1]
        if k + 1 < len(run):
            (edge,) = [e for e in product.edges
                       if e.source == mode and e.target == names[run[k + 1]["mode"]]]
            values, after = split(y), y.copy()
            for move_step in edge.chain or (edge,):
                reset = context.reset_map(move_step.moves, move_step.source)
                o = 0
                for name, dim in layout:
                    image = reset(Var((dim, 1), None, name, VarKind.STATE, dim))
                    if image is not None:
                        after[o:o + dim] = evaluate(image, values)[:, 0]
                    o += dim
                values = split(after)
            y = after
    return np.array(states) if at.size else y


def _offset(witness, name: str, dim: int) -> int:
    """Where the state ``name`` starts in the witness' stacked state."""
    layout = witness["state_layout"]
    return sum(d for _n, d in layout[:layout.index([name, dim])])


# The mission's findings: above_ground, yaw_rate, speed and tracking are violated. The
# witnesses of above_ground (a Fault at 0, then Emergency in vc), of speed (the whole
# mission up to the circle task, every other row of Inv_R kept) and of tracking (up to the
# zigzag task) are replayed on the spec's own flows and resets (:func:`_replay`), not on
# anything the analysis built.

def test_above_ground_witness_replays_on_the_spec_flows(repo_root):
    from hhv.lang.loader import load

    path = repo_root / "docs" / "examples" / "mission_findings.hhv"
    found = {r.property: r for r in check_file(path, import_root=repo_root)}
    assert found["yaw_rate"].verdict is Verdict.VIOLATED
    result = found["above_ground"]
    assert result.verdict is Verdict.VIOLATED
    witness = result.witness
    assert [step["mode"] for step in witness["run"]] == [
        "(Start_s, Start_p, start)", "(Emergency_s, Emergency_p, vc)"]
    z = _offset(witness, "Regulation.x_out", 4) + 2
    y = _replay(load(path, import_root=repo_root), witness)
    assert y[z] >= 2.0 - 1e-6    # at the ground (z = h_start)


def _up_to(witness) -> np.ndarray:
    """4,000 times before the witness' time, then one 1e-9 s before it, where its row is
    within 1e-6 of the limit (a replay gives states before the time only)."""
    return np.append(np.linspace(0.0, witness["time_s"], 4000, endpoint=False),
                     witness["time_s"] - 1e-9)


def test_speed_witness_replays_on_the_spec_flows(repo_root):
    from hhv.lang.loader import load

    path = repo_root / "docs" / "examples" / "mission_speed.hhv"
    (result,) = check_file(path, import_root=repo_root)
    assert result.verdict is Verdict.VIOLATED
    witness = result.witness
    assert witness["mode"] == "(PathC_s, PathC_p, pc)" and len(witness["run"]) > 5
    # the witness names the first row of the property that the run breaks
    axis = {"Vx": 0, "Vy": 1, "Vz": 8}[witness["constraint"].split(".")[2].split(")")[0]]
    x_in = _offset(witness, "Regulation.x_in", 11)
    states = _replay(load(path, import_root=repo_root), witness, at=_up_to(witness))
    assert abs(states[-1, x_in + axis]) >= 3.5 - 1e-6
    assert np.abs(states[:-1, [x_in, x_in + 1, x_in + 8]]).max() < 3.5


def test_attitude_witness_replays_on_the_spec_flows(repo_root):
    """Attitude: the small-angle sets stay below the limit, so only the local search on
    the model's own flows (`falsify`) finds the run. In the velocity task (vc) the
    vertical wind turns the heading, so the helicopter flies off the reference that moves
    at v_vel along the ground's x axis; the circle task (pc) starts tens of metres off
    it, and the position loop's command tilts the helicopter past pi/6 before the speed
    row of Inv_R is near its bound."""
    from hhv.lang.loader import load

    path = repo_root / "docs" / "examples" / "mission_attitude.hhv"
    (result,) = check_file(path, import_root=repo_root)
    assert result.verdict is Verdict.VIOLATED
    witness = result.witness
    assert witness["mode"] == "(PathC_s, PathC_p, pc)"
    x_in = _offset(witness, "Regulation.x_in", 11)
    x_out = _offset(witness, "Regulation.x_out", 4)
    ref = _offset(witness, "OfflinePlanner.ref", 4)
    times = _up_to(witness)
    states = _replay(load(path, import_root=repo_root), witness, at=times)
    assert max(abs(states[-1, x_in + 4]), abs(states[-1, x_in + 5])) >= np.pi / 6 - 1e-6
    # every other row of Inv_R holds on the way: speed, yaw rate, altitude, flapping
    states = states[:-1]
    assert np.abs(states[:, [x_in, x_in + 1, x_in + 8]]).max() < 3.5
    assert np.abs(states[:, x_in + 9]).max() < np.radians(15)
    assert states[:, x_out + 2].max() < 2.0
    assert np.abs(states[:, x_in + 6:x_in + 8]).max() < np.pi / 6
    # the circle task starts far off its reference
    entry = np.searchsorted(times, 126.0)
    assert np.abs(states[entry, ref:ref + 2] - states[entry, x_out:x_out + 2]).max() > 20


def test_tracking_witness_replays_on_the_spec_flows(repo_root):
    """Tracking, required in pc: the zigzag task starts off its reference after Hover1."""
    from hhv.lang.loader import load

    path = repo_root / "docs" / "examples" / "mission_tracking.hhv"
    (result,) = check_file(path, import_root=repo_root)
    assert result.verdict is Verdict.VIOLATED
    witness = result.witness
    assert witness["mode"] == "(PathZ_s, PathZ_p, pc)"
    assert witness["constraint"].endswith("where Regulation in pc")
    model = load(path, import_root=repo_root)
    x = _offset(witness, "Regulation.x_out", 4)
    ref = _offset(witness, "OfflinePlanner.ref", 4)
    vx = _offset(witness, "Regulation.x_in", 11)
    y = _replay(model, witness)
    assert np.abs(y[x:x + 3] - y[ref:ref + 3]).max() >= 3.0 - 1e-6
    # attitude and flapping stay in Inv_R on the way
    times = np.linspace(0.0, witness["time_s"], 200, endpoint=False)
    states = _replay(model, witness, at=times)
    assert states.shape[0] == times.size
    assert np.abs(states[:, vx + 4:vx + 8]).max() < np.pi / 6


def test_the_timed_witness_of_tasks_reachable_replays(repo_root):
    """The mission's `EF Hover3_s` is proved by a simulated run (no wind): replayed on the
    spec's own flows and resets, the reference is back at the start altitude when the run
    enters Hover3 (ref.z_r = 0 is Descend's guard); the helicopter is above it by the lag
    of the altitude loop on the 0.5 m/s ramp, v_climb / Kp_z = 0.5 / 0.3 m."""
    from hhv.lang.loader import load

    path = repo_root / "specs" / "helicopter" / "mission.hhv"
    model = load(path)
    (prop,) = [p for p in model.own_properties() if p.name == "tasks_reachable"]
    witness = ANALYSES[prop.kind](model, prop).witness
    ref = _offset(witness, "OfflinePlanner.ref", 4)
    x = _offset(witness, "Regulation.x_out", 4)
    y = _replay(model, witness)
    assert abs(y[ref + 2]) < 1e-6
    assert np.abs(y[x:x + 2] - y[ref:ref + 2]).max() < 0.1
    assert y[x + 2] - y[ref + 2] == pytest.approx(-0.5 / 0.3, abs=0.01)


STIFF_JOIN = """\
automaton P {
  state x1; state x2; state c;
  input disturbance w in box(-1, 1);
  mode pre  { flow { der(x1) = 0; der(x2) = 0; der(c) = 1 + 0.1 * w; } inv { c <= 1.2; } }
  mode fast { flow { der(x1) = 100 * (x2 - x1); der(x2) = w; der(c) = 0; } }
  initial pre { x1 in point(0); x2 in point(0); c in point(0); }
  edge pre -> fast when c >= 1;
}
automaton C {
  state t;
  mode run { flow { der(t) = 1; } }
  initial run { t in point(0); }
}
system S = P || C;
property lag on S: always P.x1 < 3.5 with { horizon = 5 [s]; step = 0.5 [s]; };
"""

STIFF_FIRST_STEP = """\
automaton P {
  state x1; state x2; state x3;
  input disturbance w in box(-0.6587912117603105, 0.6587912117603105);
  mode m { flow {
    der(x1) = -205.36345603148612 * x1 + 70.29644061030258 * x2 - 1.2430120751853027 * x3;
    der(x2) = 0.3073995034833794 * x2 + 0.3868736723467258 * x3;
    der(x3) = -0.3047208486793183 * x2 + 1.0710642596098483 * x3 + w;
  } }
  initial m { x1 in point(0.9004168362092431); x2 in point(-1.4527206729233824);
              x3 in point(-0.22787746321629024); }
}
automaton Q {
  mode idle { }
  initial idle { }
}
system S = P || Q;
property lagging on S: always -0.14998849998307578 * P.x1 + 1.331287938322101 * P.x2
    + 1.3380148839530246 * P.x3 < 6.6 with { horizon = 2 [s]; step = 1 [s]; };
"""


@pytest.mark.parametrize("spec", [STIFF_JOIN, STIFF_FIRST_STEP], ids=["join", "first_step"])
def test_stiff_steps_with_a_slow_part_prove_nothing_false(tmp_path, spec):
    """Both were proved (an audit of 2026-12-17): the Phi2(|A|) box of a stiff step
    (delta rho(|A|) of 50 and 205) came out negative in its slow rows, which lowered
    the input sums of a joined start's union bound and collapsed the first set's
    error box. The truths: with w = 1, the jump at t = 1/1.1 and x1(5) = 4.09 - 0.01 (1 -
    e^-409) = 4.08 > 3.5; in the one-mode lag, a bang-bang run reaches 7.03 > 6.6 at
    t = 2. Both are now violated, by a replayed run."""
    path = tmp_path / "stiff.hhv"
    path.write_text(spec)
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED, result.message
    assert result.witness is not None


BIG_GAIN = """\
automaton P {
  state x;
  state y;
  input disturbance u in box(-1, 1);
  mode m { flow { der(x) = 5 * x + GAIN * y + u; der(y) = 5 * y; } }
  initial m { x in point(0); y in point(0); }
}
automaton C {
  mode c { }
  initial c { }
}
system S = P || C;
property below on S: always P.x <= 0.69 with { horizon = 0.3 [s]; step = 0.1 [s]; };
property above on S: always P.x <= 0.70 with { horizon = 0.3 [s]; step = 0.1 [s]; };
"""


@pytest.mark.parametrize("gain", ["1", "1e16"])
def test_a_large_gain_on_a_state_that_stays_zero_changes_nothing(tmp_path, gain):
    """y stays 0, so sup x over [0, 0.3] = (e^1.5 - 1)/5 = 0.69634 (u = 1) for any gain on
    y. With 1e16 the error box's exponential has a norm of 1e15: 52 squarings, whose
    rounding a fixed allowance did not cover, and `x <= 0.69` was proved (an audit of
    2026-12-17). Now it is violated, and `x <= 0.70` proved with the bound at the truth."""
    path = tmp_path / "big_gain.hhv"
    path.write_text(BIG_GAIN.replace("GAIN", gain))
    below, above = check_file(path)
    assert below.verdict is Verdict.VIOLATED, below.message
    assert above.verdict is Verdict.PROVED, above.message
    (entry,) = above.certificate["constraints"]
    assert (np.exp(1.5) - 1) / 5 <= entry["bound"] <= (np.exp(1.5) - 1) / 5 + 1e-3


def test_sets_that_overflow_give_unknown_not_an_internal_error(tmp_path):
    """x' = 800 x grows past floating point within 2 s: the sets cannot be computed, and
    the verdict says so (it was an internal error, exit 4)."""
    path = tmp_path / "blow.hhv"
    path.write_text("""\
automaton P {
  state x;
  mode m { flow { der(x) = 800 * x; } }
  initial m { x in point(1); }
}
automaton Q {
  mode idle { }
  initial idle { }
}
system S = P || Q;
property p on S: always P.x < 10 with { horizon = 2 [s]; step = 1 [s]; };
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN, result.message
    assert "overflow floating point" in result.message
    assert "not supported" not in result.message     # the analysis applies; it cannot decide


def test_an_equality_is_never_proved_from_one_side(tmp_path):
    """x stays at -1: x == 0 is false, and x <= 0 alone would hold; it must not be proved."""
    path = tmp_path / "flat.hhv"
    path.write_text(textwrap.dedent("""\
        automaton A {
          state x;
          mode m { flow { der(x) = 0; } }
          initial m { x in point(-1); }
        }
        automaton B {
          mode n { }
          initial n { }
        }
        system S = A || B;
        property zero on S: always A.x == 0 with { horizon = 1 [s]; };
        property below on S: always A.x <= 0 with { horizon = 1 [s]; };
        """))
    found = {r.property: r for r in check_file(path)}
    assert found["zero"].verdict is not Verdict.PROVED
    assert found["below"].verdict is Verdict.PROVED


SMALL_ANGLE = """\
automaton A {
  state x;
  state y [rad];
  mode m { flow { der(x) = 1 - cos(y); der(y) = 0; } }
  initial m { x in point(0); y in box(1.4, 1.5); }
}
automaton B {
  mode n { }
  initial n { }
}
system S = A || B;
property exact on S: always A.x < 0.5 with { horizon = 2 [s]; step = 0.01 [s]; };
property approximate on S: always A.x < 0.5 linearised
    with { horizon = 2 [s]; step = 0.01 [s]; };
property slow on S: always A.x < 2 with { horizon = 2 [s]; step = 0.01 [s]; };
"""


def test_the_enclosure_never_proves_what_only_the_small_angle_model_satisfies(tmp_path):
    """x' = 1 - cos(y) with y near 1.45 rad: the small-angle model (cos = 1) keeps x at 0,
    the true flow takes x past 0.5 within a second. Only the named approximation is
    proved; the enclosure finds the violation by simulation, and proves a bound that
    does hold (x <= 2 * (1 - cos 1.5) < 2 over 2 s)."""
    path = tmp_path / "angle.hhv"
    path.write_text(SMALL_ANGLE)
    found = {r.property: r for r in check_file(path)}
    approximate = found["approximate"]
    assert approximate.verdict is Verdict.PROVED
    assert "small-angle" in approximate.method and "approximation" in approximate.message
    assert approximate.approximation == "linearised (the small-angle model)"
    from hhv.check.verdict import Report
    from hhv.report import report_text
    last = report_text(Report(list(found.values()), [str(path)])).splitlines()[-1]
    assert last.endswith("2 proved, 1 violated, 0 unknown, 0 error (1 of the proved and "
                         "violated about a named approximation, `linearised`, not the model)")
    exact = found["exact"]
    assert exact.approximation is None
    assert exact.verdict is Verdict.VIOLATED
    assert exact.witness["value"] >= 0.5 and exact.witness["time_s"] < 1.0
    slow = found["slow"]
    assert slow.verdict is Verdict.PROVED and "assume-guarantee" in slow.message
    assert 0 < slow.margin < 2 - 2 * (1 - np.cos(1.5)) + 1e-6


TAYLOR = """\
automaton A {
  state p;
  state q;
  state th [rad];
  mode m { flow { der(p) = sin(th); der(q) = 2 * cos(th + 1); der(th) = 0; } }
  initial m { p in point(0); q in point(0); th in point(0.3); }
}
automaton B {
  mode n { }
  initial n { }
}
system S = A || B;
property sine_small on S: always A.p < 0.25 linearised with { horizon = 1 [s]; };
property sine_large on S: always A.p < 0.35 linearised with { horizon = 1 [s]; };
property offset_small on S: always A.q < 0.56 linearised with { horizon = 1 [s]; };
property offset_large on S: always A.q < 0.6 linearised with { horizon = 1 [s]; };
"""


def test_the_small_angle_model_is_the_first_order_taylor_polynomial_at_zero(tmp_path):
    """`linearised` takes sin(th) as th and 2 cos(th + 1) as 2 cos 1 - 2 sin(1) th: with
    th = 0.3, p grows at 0.3 and q at 2 cos 1 - 0.6 sin 1 = 0.5757 per second. Taking every
    atom at its value at zero instead (hhv before 2026-12-22) kept p at 0 and took q to
    2 cos 1 = 1.08, which proved sine_small and refuted offset_large."""
    path = tmp_path / "taylor.hhv"
    path.write_text(TAYLOR)
    found = {r.property: r for r in check_file(path)}
    q = 2 * np.cos(1) - 0.6 * np.sin(1)
    assert found["sine_small"].verdict is Verdict.VIOLATED
    assert found["sine_small"].witness["time_s"] == pytest.approx(0.25 / 0.3, abs=1e-4)
    assert found["sine_large"].verdict is Verdict.PROVED
    assert found["sine_large"].margin == pytest.approx(0.05, abs=1e-3)
    assert found["offset_small"].verdict is Verdict.VIOLATED
    assert found["offset_small"].witness["time_s"] == pytest.approx(0.56 / q, abs=1e-4)
    assert found["offset_large"].verdict is Verdict.PROVED
    assert found["offset_large"].margin == pytest.approx(0.6 - q, abs=1e-3)
    for result in found.values():
        assert "small-angle" in result.method


HOVER = """\
import "regulation.hhv";
automaton Hold {
  output signal r[4];
  output event cmd_r : {cmd_p, cmd_v};
  mode go { output { r = zeros(4, 1); } }
  initial go { }
}
system Hover = Hold || Regulation {
  connect Hold.cmd_r -> Regulation.cmd { cmd_p -> cmd_P; cmd_v -> cmd_V; }
}
property drift on Hover:
    always abs(Regulation.x_out.x) < 100 [m] and abs(Regulation.x_out.y) < 100 [m]
    with { horizon = 6 [s]; step = 0.02 [s]; };
"""
#: Initial states of the hover test: flying forward at 1.5-2 m/s with a heading of 1-1.3 rad,
#: so that the small-angle model (x' = Vx) sends the helicopter the wrong way.
HOVER_INIT = """\
  initial vc {
    x_in in box([1.5; -0.2; -0.05; -0.05; -0.05; -0.05; -0.02; -0.02; -0.2; -0.05; -0.05],
                [2.0; 0.2; 0.05; 0.05; 0.05; 0.05; 0.02; 0.02; 0.2; 0.05; 0.05]);
    x_out in box([-1; -1; -1; 1.0], [1; 1; 1; 1.3]);
  }
"""


def test_nonlinear_simulations_stay_inside_the_enclosed_sets(tmp_path, specs_dir):
    """Hover in vc, where x_out' = Omega'(Theta) C x_in moves the position through sines and
    cosines of the heading (1-1.3 rad at the start, drifting under the wind): the
    enclosure closes, and runs of the spec's own flows (evaluate(), solve_ivp) from random
    initial states in the initial set, under random piecewise-constant wind in its box,
    stay inside the computed sets (membership in a zonotope of their time interval) and
    below the flowpipe's bounds in random directions."""
    import re

    from hhv.check.reachability import _Linearised, _reach
    from hhv.compose.product import composed_flows
    from hhv.lang.loader import load

    for name in ("plant.hhv", "plant.toml"):
        (tmp_path / name).write_text((specs_dir / name).read_text())
    regulation = (specs_dir / "regulation.hhv").read_text()
    regulation = re.sub(r"  initial start \{.*?\n  \}\n", HOVER_INIT, regulation, flags=re.S)
    (tmp_path / "regulation.hhv").write_text(regulation)
    (tmp_path / "hover.hhv").write_text(HOVER)
    model = load(tmp_path / "hover.hhv")
    prop = model.properties[0]
    linear = _Linearised(model, prop)
    analysis = _reach(model, linear, prop.horizon, prop.step)
    flowpipe, rounds, why = analysis.enclosed()
    assert flowpipe is not None and rounds >= 2, why       # the enclosure closed
    (piece,) = flowpipe.pieces
    system = model.system("Hover")
    flows = composed_flows(system, ("go", "vc"))
    layout = list(linear.states.items())
    wind = {f"{c.name}.{d.name}": d.bound.interval_hull()
            for c in system.components for d in c.disturbances}
    ((_mode, start),) = analysis.initial
    start = start.interval_hull()            # the box of Init
    rng = np.random.default_rng(5)
    directions = rng.normal(size=(6, linear.n))
    checked = 0
    for _run in range(6):
        y = rng.uniform(start.low, start.high)
        switches = np.sort(rng.uniform(0, prop.horizon, size=5))
        gusts = [{n: rng.uniform(h.low, h.high) for n, h in wind.items()} for _ in range(6)]

        def rhs(t, y, switches=switches, gusts=gusts):
            values, o = {}, 0
            for name, dim in layout:
                values[name] = y[o:o + dim]
                o += dim
            values.update(gusts[int(np.searchsorted(switches, t))])
            return _stacked_flow(flows, layout, values, y.size)

        times = np.linspace(0.0, prop.horizon * (1 - 1e-9), 25)
        solution = solve_ivp(rhs, (0.0, prop.horizon), y, t_eval=times, rtol=1e-10,
                             atol=1e-12, max_step=0.05)
        for t, x in zip(solution.t, solution.y.T):
            starts = piece.starts_ends()[0]
            k = max(0, int(np.searchsorted(starts, t, side='right')) - 1)
            assert piece.sets[k].contains(x, tol=1e-7)
            for d in directions:
                assert d @ x <= flowpipe.bound(d, t, t) + 1e-7
            checked += 1
    assert checked == 6 * 25


def test_never_a_region_by_rows_and_by_linear_program():
    """_meets on the square [-1, 1]^2: one row alone separates, the rows together
    separate (each alone meets it: the linear program's combined row decides), or
    the region meets the square (worked out by hand)."""
    from hhv.check.reachability import _meets, _Region
    from hhv.reach.hybrid import HybridFlowpipe, Piece
    from hhv.sets import Zonotope

    square = HybridFlowpipe([Piece("m", [Zonotope([0.0, 0.0], np.eye(2))], 1.0, 0.0, 0.0, 0)])

    def region(H, b):
        return _Region("R", np.array(H, dtype=float), np.array(b, dtype=float),
                       tuple(f"row {i}" for i in range(len(b))), None)

    # x >= 1.5: the row x >= 1.5 misses the square by 0.5
    meetings, closest, programs = _meets(square, region([[-1, 0]], [-1.5]), 1.0, 0.0)
    assert not meetings and programs == 0 and abs(closest[0] - 0.5) < 1e-12
    # the same within a rounding allowance of 0.6 per unit of the row's 1-norm: it meets
    meetings, _closest, _programs = _meets(square, region([[-1, 0]], [-1.5]), 1.0, 0.6)
    assert meetings == [(square.pieces[0], 0)]
    # x + y >= 1.5 and x <= 0.2: each row meets the square, together they do not
    # (x <= 0.2 leaves y >= 1.3). The dual weighs both rows by 1/2: -y/2 <= -0.65 holds
    # in the region, and -y/2 >= -0.5 on the square, 0.15 above
    meetings, closest, programs = _meets(square, region([[-1, -1], [1, 0]], [-1.5, 0.2]), 1.0,
                                         0.0)
    assert not meetings and programs == 1 and closest[1] == ""
    assert abs(closest[0] - 0.15) < 1e-9
    # x + y >= 1.5 and x <= 0.6: (0.6, 0.9) is in both
    meetings, _closest, programs = _meets(square, region([[-1, -1], [1, 0]], [-1.5, 0.6]), 1.0,
                                          0.0)
    assert meetings == [(square.pieces[0], 0)] and programs == 1


NEVER = ROOM.split("property warm")[0] + """\
property cold on Room: never Heater.x < 0.3 with { horizon = 10 [s]; step = 0.01 [s]; };
property either on Room: never Heater.x < 0.3 or (Heater in off and Heater.x > 1.6)
    with { horizon = 10 [s]; step = 0.01 [s]; };
property window on Room:
    never Heater.x > 1.2 and Heater.x < 1.3 and Clock.t > 1 and Clock.t < 2
    with { horizon = 10 [s]; step = 0.01 [s]; };
"""


def test_never_on_the_thermostat(tmp_path):
    """`never P`: regions the sets stay away from are proved, with the closest approach;
    the window that the heater passes through after its first switch (x from 1.3 down
    to 1.2, t about 1.13 to 1.21 s) is violated, and the witness replays into it."""
    path = tmp_path / "never.hhv"
    path.write_text(NEVER)
    found = {r.property: r for r in check_file(path)}
    cold, either = found["cold"], found["either"]
    assert cold.verdict is Verdict.PROVED and 0 < cold.margin < 0.2   # x stays above 0.5
    assert either.verdict is Verdict.PROVED
    assert [e["region"] for e in either.certificate["regions"]] == [
        "Heater.x < 0.3", "Heater in off and Heater.x > 1.6"]
    window = found["window"]
    assert window.verdict is Verdict.VIOLATED, window.message
    witness = window.witness
    assert witness["mode"] == "(off, run)" and 1.0 < witness["time_s"] < 2.0
    # replay: x' = -x + 2 + d in on until x = 1.5, then x' = -x + d, d = 0.05 xi
    x, t = witness["initial_state"][0], 0.0
    switch = witness["run"][1]["from_s"]
    segments = witness["disturbance"] + [{"from_s": np.inf}]
    for seg, nxt in zip(segments, segments[1:]):
        for a, b, on in ((seg["from_s"], min(nxt["from_s"], switch), True),
                         (max(seg["from_s"], switch), nxt["from_s"], False)):
            b = min(b, witness["time_s"])
            if b > a:
                d = 0.05 * seg["xi"][0]
                sol = solve_ivp(lambda _t, y, d=d, on=on: -y + (2 if on else 0) + d, (a, b),
                                [x], rtol=1e-10, atol=1e-12)
                x, t = sol.y[0, -1], b
    assert abs(t - witness["time_s"]) < 1e-9 and 1.2 < x < 1.3


def test_never_is_not_proved_by_the_invariant_it_restates(tmp_path):
    """The heater's invariant x <= 1.5 forces the switch; `never x > 1.5` in on restates
    it, so that row is a requirement, not an invariant (docs/reachability.md 4): it cuts
    no set and blocks no run, and a run that keeps heating past 1.5 is a witness. (As an
    invariant it would cut the sets at 1.5, and the verdict would be unknown.)"""
    path = tmp_path / "restated.hhv"
    path.write_text(ROOM.split("property warm")[0] + """\
property over on Room: never Heater.x > 1.5 and Heater in on
    with { horizon = 5 [s]; step = 0.01 [s]; };
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED and result.witness["mode"] == "(on, run)"
    assert result.witness["value"] > 1.5        # x, past the switching level


def test_a_restated_row_is_found_across_a_rounding_boundary(tmp_path):
    """The property restates the invariant's row through a limit one ulp away from it,
    on either side of a 12-decimal rounding boundary (1.4222857559795 and the float
    just below it, 1.4222857559794997): still the same row, so it is a requirement and
    the run that keeps heating is a witness. (Keys rounded at 12 decimals split the two
    rows, and the invariant would then cut the sets at the property's own limit.)"""
    level, below = "1.4222857559795", "1.4222857559794997"
    assert float(below) == np.nextafter(float(level), 0)
    path = tmp_path / "restated.hhv"
    path.write_text(ROOM.split("property warm")[0].replace("1.5", level) + f"""\
property over on Room: never Heater.x > {below} and Heater in on
    with {{ horizon = 5 [s]; step = 0.01 [s]; }};
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED, result.message
    assert result.witness["mode"] == "(on, run)" and result.witness["value"] > float(level)


def test_rows_are_the_same_up_to_a_positive_factor_and_rounding():
    """same_row: 2x <= 3 is x <= 1.5; x <= 1.5 + 1e-12 is too (rounding), x <= 1.5001
    and -x <= -1.5 are not."""
    a = np.array([1.0, 0.0])
    assert same_row(row_key(2 * a, 3.0), row_key(a, 1.5))
    assert same_row(row_key(a, 1.5 + 1e-12), row_key(a, 1.5))
    assert not same_row(row_key(a, 1.5001), row_key(a, 1.5))
    assert not same_row(row_key(-a, -1.5), row_key(a, 1.5))
    assert not same_row(row_key(np.array([1.0]), 1.5), row_key(a, 1.5))


def test_a_witness_keeps_the_invariant_between_the_solver_steps(tmp_path):
    """x = sin t, y = cos t must keep x <= 0.999, which it breaks for 0.09 s around
    pi/2, within one solver step: every run is time-locked at t = 1.526, with y >= 0.04,
    so `always y > -0.5` holds. The sets run on past that instant (each is cut as a
    whole), and the simulated run that passes y = -0.5 at t = 2.09 was a witness
    (a false `violated`) while the invariant was checked at the solver's steps only."""
    path = tmp_path / "cut.hhv"
    path.write_text("""\
automaton A {
  state x;
  state y;
  mode m { flow { der(x) = y; der(y) = -x; } inv { x <= 0.999; } }
  initial m { x in point(0); y in point(1); }
}
automaton Z { mode z { } initial z { } }
system S = A || Z;
property above on S: always A.y > -0.5 with { horizon = 3 [s]; step = 0.5 [s]; };
""")
    (result,) = check_file(path)
    assert result.verdict is not Verdict.VIOLATED, result.message


def test_never_of_a_mode_alone_is_decided_by_the_sets(tmp_path):
    """`never Heater in off` asks when the mode is reached, which the untimed product
    cannot tell: the heater first switches off at about 1 s (x from [0.6, 0.7] to 1.5
    under x' = -x + 2 + d), so within 0.5 s no set is in off (proved), and within 5 s
    a simulated run enters it (violated; it was unknown)."""
    path = tmp_path / "modes.hhv"
    path.write_text(ROOM.split("property warm")[0] + """\
property soon on Room: never Heater in off with { horizon = 0.5 [s]; };
property later on Room: never Heater in off with { horizon = 5 [s]; };
""")
    soon, later = check_file(path)
    assert soon.verdict is Verdict.PROVED, soon.message
    assert later.verdict is Verdict.VIOLATED, later.message
    assert later.witness["mode"] == "(off, run)" and 0.8 < later.witness["time_s"] < 1.2


def test_never_is_never_proved_when_a_simulation_enters_the_region(tmp_path, planar):
    """Random stable planar systems with a disturbance, and a box region near the
    nominal trajectory: whenever a simulated run (random initial state, random
    piecewise-constant disturbance) enters the region, `never` is not proved; when it
    is proved, its margin is no more than the simulations' closest approach (in the
    box's own rows: how far outside the farthest row a state is)."""
    rng = np.random.default_rng(11)
    proved = entered = 0
    for trial in range(30):
        system = planar(rng, 0.2, lambda rng: rng.uniform(-1, 1, size=2), 0.05, 0.2)
        # a box centred on the nominal state at a random time, shifted by a random offset
        t_mid = rng.uniform(0.3, 2.5)
        centre = _expm_apply(system.A, system.x0, t_mid) + rng.normal(scale=0.3, size=2)
        half = rng.uniform(0.03, 0.1, size=2)
        low, high = centre - half, centre + half
        path = tmp_path / f"r{trial}.hhv"
        path.write_text(system.spec() + _never_box(low, high, digits=6))
        (result,) = check_file(path)
        closest = _closest_approach(low, high, system.runs(rng, 3.0))
        if closest < 0:               # a run went inside
            entered += 1
            assert result.verdict is not Verdict.PROVED, (trial, result.message)
        if result.verdict is Verdict.PROVED:
            proved += 1
            # the rows have unit coefficients: a row, or a convex combination of rows,
            # that keeps every set g away keeps every run at least g outside the box
            assert 0 < result.margin <= closest + 1e-9, (trial, result.margin, closest)
    assert proved >= 5 and entered >= 5     # both kinds of case were drawn (10 and 14)


def _never_box(low, high, digits: int = 9) -> str:
    """`never` of the box low < (p, q) < high over 3 s, as spec text."""
    def f(v):
        return f"{v:.{digits}f}"
    return f"""\
property region on S: never P.x.p > {f(low[0])} and P.x.p < {f(high[0])}
    and P.x.q > {f(low[1])} and P.x.q < {f(high[1])}
    with {{ horizon = 3 [s]; step = 0.01 [s]; }};
"""


def _closest_approach(low, high, runs) -> float:
    """The least, over the runs' states, of how far outside the box's farthest row a
    state is (negative: a run went inside)."""
    return min(float(np.maximum(low[:, None] - y, y - high[:, None]).max(axis=0).min())
               for y in runs)


def _expm_apply(A, x0, t):
    from scipy.linalg import expm
    return expm(A * t) @ x0


def test_always_is_never_proved_when_a_simulated_switching_run_breaks_it(tmp_path,
                                                                        switching):
    """Random planar states that switch between two flows at any time inside guard
    windows, with a reset on one edge and the invariants that end each mode, and a
    random linear function with a limit near the simulated runs' largest value: every
    complete bound is at or above every run; whenever a run breaks the limit, `always`
    is not proved; a margin is at most the runs' room below the limit; every witness
    of a violation replays in an independent simulation (its jumps allowed where they
    are taken, the invariants kept on the way, the limit reached). The last five are 60
    times faster over a horizon 60 times shorter: stiff at the step, so that their
    visits start with the lead-in."""
    rng = np.random.default_rng(7)
    verdicts = {verdict: 0 for verdict in Verdict}
    bounded = 0
    for trial, speed in enumerate([1.0] * 15 + [60.0] * 5):
        system = switching(rng, speed=speed)
        horizon = 3.0 / speed
        angle = rng.uniform(0, 2 * np.pi)
        a = np.array([np.cos(angle), np.sin(angle)])
        values = np.concatenate([a @ y for y in system.runs(rng, horizon)])
        top, spread = float(values.max()), float(values.max() - values.min())
        limit = top + spread * rng.uniform(-0.05, 0.4)
        path = tmp_path / f"s{trial}.hhv"
        path.write_text(system.spec() + f"""\
property bound on S: always {a[0]:.9f} * P.x.p + {a[1]:.9f} * P.x.q < {limit:.9f}
    with {{ horizon = {horizon:.9f} [s]; step = 0.01 [s]; }};
""")
        (result,) = check_file(path)
        verdicts[result.verdict] += 1
        certificate = result.certificate or {}
        if certificate.get("complete") and certificate["constraints"][0]["bound"] is not None:
            bounded += 1
            assert certificate["constraints"][0]["bound"] >= top - 1e-9, (trial, top)
        if top >= limit:
            assert result.verdict is not Verdict.PROVED, (trial, result.message)
        if result.verdict is Verdict.PROVED:
            assert 0 < result.margin <= limit - top + 1e-9, (trial, result.margin)
        if result.verdict is Verdict.VIOLATED:
            x = system.replay(result.witness)
            assert a @ x >= limit - 1e-6, (trial, float(a @ x), limit)
    # every kind of case was drawn: with this seed 9 proved (3 of them stiff), 2 violated,
    # 9 unknown, and 16 complete bounds (of the first 15: 6 proved and 13 complete bounds;
    # 2 and 6 with the interval hull as the only start set)
    assert verdicts[Verdict.PROVED] >= 6 and verdicts[Verdict.VIOLATED] >= 2, verdicts
    assert bounded >= 12, bounded


def test_never_is_never_proved_when_a_simulated_switching_run_enters_the_region(
        tmp_path, switching):
    """The switching systems of the test above, with a small box near a simulated run:
    whenever a run enters the box, `never` is not proved; a margin is at most the runs'
    closest approach (in the box's rows, which have unit coefficients); a witness
    replays into the box in the test's own simulation."""
    rng = np.random.default_rng(12)
    verdicts = {verdict: 0 for verdict in Verdict}
    entered = 0
    for trial in range(12):
        system = switching(rng)
        runs = list(system.runs(rng, 3.0))
        near = runs[0][:, rng.integers(runs[0].shape[1])]
        centre = near + rng.normal(scale=0.3, size=2)
        half = rng.uniform(0.03, 0.1, size=2)
        low, high = centre - half, centre + half
        path = tmp_path / f"n{trial}.hhv"
        path.write_text(system.spec() + _never_box(low, high))
        (result,) = check_file(path)
        verdicts[result.verdict] += 1
        closest = _closest_approach(low, high, runs)
        if closest < 0:               # a run went inside
            entered += 1
            assert result.verdict is not Verdict.PROVED, (trial, result.message)
        if result.verdict is Verdict.PROVED:
            assert 0 < result.margin <= closest + 1e-9, (trial, result.margin, closest)
        if result.verdict is Verdict.VIOLATED:
            x = system.replay(result.witness)
            assert np.all(x >= low - 1e-6) and np.all(x <= high + 1e-6), (trial, x)
    # every kind of case was drawn: with this seed 2 proved, 6 violated, 4 unknown, and 8
    # regions that a run entered (a witness once listed a jump planned after the
    # violation, which no run had taken: the run now ends with the violation's visit)
    assert verdicts[Verdict.PROVED] >= 2 and verdicts[Verdict.VIOLATED] >= 4, verdicts


# Found by a random audit (seed 1006): the reset edge l0 -> l1 lands where l1's
# invariant fails, for every state of the run; the witness search once took it twice at
# t = 0, through visits of zero length whose invariant it did not check, and reported a
# violation that no run of the model has (150 simulated runs reach q = 0.991 at most).
ZERO_LENGTH_VISITS = """\
automaton L {
  state lx (p, q);
  input disturbance d in box(-0.3, 0.3);
  mode l0 { flow { der(lx.p) = -0.8167 * lx.p - 1.1179 * lx.q + 0.057 * d + 0.3627;
                   der(lx.q) = 0.5867 * lx.p - 0.0094 * lx.q + d + 0.0738; } }
  mode l1 { flow { der(lx.p) = d + 0.006; der(lx.q) = -0.1997; }
            inv { 2.058 * lx.p + 0.985 * lx.q <= -0.191; } }
  initial l0 { lx in point([0.0516439; -0.0802508]); }
  edge l0 -> l1 reset { lx.p := 1.099 * lx.p + 0.167 * lx.q + 0.259;
                        lx.q := -0.207 * lx.p + 0.896 * lx.q + 0.243; };
  edge l0 -> l1 when 0.318 * lx.p - 0.716 * lx.q <= 1.163;
  edge l1 -> l0 when -2.058 * lx.p - 0.985 * lx.q <= 0.241 reset { lx.p := 1.194 * lx.p - 0.093 * lx.q + 0.038; };
  edge l1 -> l0 when 3.848 * lx.p + 0.936 * lx.q <= -1.3;
}
automaton D { mode n { } initial n { } }
system S = L || D;
property p on S: always L.lx.q <= 1.14727 with { horizon = 7.47 [s]; step = 0.1 [s]; };
"""


def test_a_witness_never_passes_through_a_visit_whose_invariant_fails_on_entry(tmp_path):
    path = tmp_path / "zero_length.hhv"
    path.write_text(ZERO_LENGTH_VISITS)
    (result,) = check_file(path)
    assert result.verdict is not Verdict.VIOLATED, result.witness


def test_the_witness_search_of_a_system_without_disturbances_ends(tmp_path):
    """No disturbance: the linear program over the disturbance has no variable, and is
    not run (it once raised an internal error). The sets pass the limit (their start
    windows are wide), so the verdict is unknown; the true bound is 4 (m1 until x = 1,
    m2 until the clock reaches 2, then 2 s of m3)."""
    path = tmp_path / "still.hhv"
    path.write_text("""\
automaton A {
  state x;
  state c;
  mode m1 { flow { der(x) = 1; der(c) = 1; } inv { x <= 1; } }
  mode m2 { flow { der(x) = -1; der(c) = 1; } inv { c <= 2; } }
  mode m3 { flow { der(x) = 2; der(c) = 0; } }
  initial m1 { x in box(0, 0.5); c in point(0); }
  edge m1 -> m2 when x >= 0.2;
  edge m2 -> m3 when c >= 2;
}
automaton D { mode n { } initial n { } }
system S = A || D;
property p on S: always A.x <= 4.5 with { horizon = 4 [s]; step = 0.03 [s]; };
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN and "no simulated witness" in result.message


def test_a_violation_from_a_corner_of_the_initial_set_is_found(tmp_path):
    """An undamped rotation from a box: p(t) peaks at |(p, q)(0)|, 1.005 from the
    centre (0.1, 1.0) and 1.118 from the corner (0.2, 1.1), so a limit of 1.05 is broken
    only from near that corner. The witness starts there, and an independent
    simulation of it passes the limit."""
    path = tmp_path / "corner.hhv"
    path.write_text("""\
automaton P {
  state x (p, q);
  input disturbance d in box(-0.01, 0.01);
  mode m { flow { der(x.p) = x.q; der(x.q) = -x.p + d; } }
  initial m { x in box([0; 0.9], [0.2; 1.1]); }
}
automaton D { mode n { } initial n { } }
system S = P || D;
property p on S: always P.x.p < 1.05 with { horizon = 3 [s]; step = 0.01 [s]; };
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED, result.message
    w = result.witness
    x0 = np.array(w["initial_state"])
    assert np.allclose(x0, [0.2, 1.1])
    segments = w["disturbance"] + [{"from_s": w["time_s"]}]
    x = x0
    for seg, nxt in zip(segments, segments[1:]):
        d = 0.01 * seg["xi"][0]
        sol = solve_ivp(lambda _t, y, d=d: [y[1], -y[0] + d], (seg["from_s"], nxt["from_s"]),
                        x, rtol=1e-11, atol=1e-12)
        x = sol.y[:, -1]
    assert x[0] >= 1.05 - 1e-6, x


# Found by an audit: Init is the union of an automaton's `initial` declarations, and the
# same mode may be declared more than once (docs/language.md 5.6); the analyses once
# read only the first declaration of a mode, so a property broken only from a later one
# was proved.
TWO_INITIALS = """\
automaton U {
  state x;
  mode m { flow { der(x) = 0; } }
  mode stop { flow { der(x) = 0; } }
  initial m { FIRST }
  initial m { SECOND }
  edge m -> stop when x <= 2;
}
automaton B { mode n { } initial n { } }
system S = U || B;
property low on S: always U.x <= 1 with { horizon = 2 [s]; step = 0.01 [s]; };
property never_high on S: never U.x >= 4 with { horizon = 2 [s]; step = 0.01 [s]; };
property soon on S: eventually U.x <= 0.5 within 0.1 [s];
property stuck on S: deadlock_free except U in stop;
"""


@pytest.mark.parametrize("order", ["small first", "large first"])
def test_every_initial_declaration_of_a_mode_is_part_of_init(tmp_path, order):
    """x(0) in [0, 0.1] or x(0) = 5, and nothing moves in m: from 5, `low`, `never_high`
    and `soon` fail at once; whatever the order of the declarations, they are violated,
    with witnesses from x = 5. `stuck` is not proved: from x = 5 the only edge out of m
    (x <= 2) can never be taken, and m is a start mode where nothing moves, whose edges
    are checked on the whole of Init."""
    small, large = "x in box(0, 0.1);", "x in point(5);"
    first, second = (small, large) if order == "small first" else (large, small)
    path = tmp_path / "two.hhv"
    path.write_text(TWO_INITIALS.replace("FIRST", first).replace("SECOND", second))
    results = {r.property.split(".")[-1]: r for r in check_file(path)}
    for name in ("low", "never_high", "soon"):
        assert results[name].verdict is Verdict.VIOLATED, (name, results[name].message)
        assert results[name].witness["initial_state"][0] == pytest.approx(5.0), name
    assert results["stuck"].verdict is not Verdict.PROVED, results["stuck"].message


@pytest.mark.parametrize("flow, start, reason", [
    # found by an audit: each raised an internal error
    ("der(p.x) = tan(p.th); der(p.th) = w;", "[0; 1.3], [0.1; 1.5]", "pole"),
    ("der(p.x) = sqrt(p.th); der(p.th) = -p.th;", "[0; 0], [0.1; 0.5]", "leaves its domain"),
    ("der(p.x) = sin(p.th - p.th + 1) * p.x; der(p.th) = 0;", "[0; 0], [0.1; 0.5]",
     "does not depend on the states"),
])
def test_an_atom_that_cannot_be_enclosed_gives_unknown_with_the_reason(tmp_path, flow,
                                                                         start, reason):
    """tan over a range that reaches pi/2, sqrt over a range that the widened
    assumption takes below 0 (the sets reach 0), an atom whose argument is a constant:
    the verdict is unknown and says why."""
    path = tmp_path / "atom.hhv"
    path.write_text(f"""\
automaton U {{
  state p (x, th);
  input disturbance w in box(-0.1, 0.1);
  mode m {{ flow {{ {flow} }} }}
  initial m {{ p in box({start}); }}
}}
automaton B {{ mode n {{ }} initial n {{ }} }}
system S = U || B;
property p on S: always U.p.x <= 10 with {{ horizon = 2 [s]; }};
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN and reason in result.message, result.message


# An initial mode entered both directly and through an urgent edge at time 0: the
# collapsed product once kept only the first way in (here the direct one), so the
# states that the edge's reset puts there were left out of the sets and `low` was proved.
ENTERED_AT_ONCE = """\
automaton L {
  output event e = mode;
  mode s0 { }
  mode s1 { }
  initial s1 { }
}
automaton F {
  state x;
  input event e : {s0, s1};
  mode f0 { flow { der(x) = 0; } }
  mode f1 { flow { der(x) = 0; } }
  initial f1 { x in point(0); }
  initial f0 { x in point(0); }
  edge f0 -> f1 on s1 reset { x := x + 10; };
}
system S = L || F;
property low on S: always F.x < 5 with { horizon = 1 [s]; step = 0.1 [s]; };
property high on S: always F.x < 20 with { horizon = 1 [s]; step = 0.1 [s]; };
"""


def test_every_way_into_an_initial_mode_at_time_0_is_in_its_sets(tmp_path):
    """(s1, f0) is transient: F takes f0 -> f1 at once, with x := 10. So x is 0 or 10
    in (s1, f1): `low` fails (not proved), `high` holds with a margin of 10."""
    path = tmp_path / "at_once.hhv"
    path.write_text(ENTERED_AT_ONCE)
    results = {r.property.split(".")[-1]: r for r in check_file(path)}
    assert results["low"].verdict is not Verdict.PROVED, results["low"].message
    assert results["high"].verdict is Verdict.PROVED, results["high"].message
    assert results["high"].margin == pytest.approx(10.0, abs=1e-6)


@pytest.mark.parametrize("invariant", ["x in box(-1, 1)", "x + q <= 1"],
                         ids=["box", "disturbance"])
def test_a_witness_keeps_every_atom_of_the_invariant(tmp_path, invariant):
    """x' = 1 under the invariant: every run is time-locked when x reaches its bound, so
    x never reaches 1.5. The sets left the atom out (a set or a disturbance), which only
    enlarges them, but the witness did too, and simulated past the bound to a false
    violation (a second audit of 2026-12-17). A box is now read as its rows."""
    path = tmp_path / "inv.hhv"
    path.write_text(f"""\
automaton A {{
  state x;
  input disturbance q in box(0, 1);
  mode m {{ flow {{ der(x) = 1; }} inv {{ {invariant}; }} }}
  initial m {{ x in point(0); }}
}}
automaton C {{ state c; mode k {{ flow {{ der(c) = 1; }} }} initial k {{ c in point(0); }} }}
system S = A || C;
property al on S: always A.x <= 1.5 with {{ horizon = 3; }};
property nv on S: never A.x >= 1.5 with {{ horizon = 3; }};
""")
    for result in check_file(path):
        assert result.verdict is not Verdict.VIOLATED, (result.property, result.message)
        if invariant.startswith("x in"):
            assert result.verdict is Verdict.PROVED, result.message


def test_a_jump_at_the_horizon_is_kept(tmp_path):
    """b is entered at t = 1 exactly, the horizon: `never A in b` must not be proved (the
    jump was dropped when it came at the horizon itself)."""
    path = tmp_path / "at_horizon.hhv"
    path.write_text("""\
automaton A {
  state t;
  mode w { flow { der(t) = 1; } inv { t <= 1; } }
  mode b { flow { der(t) = 1; } }
  initial w { t in point(0); }
  edge w -> b when t >= 1;
}
automaton C { state c; mode m { flow { der(c) = 1; } } initial m { c in point(0); } }
system S = A || C;
property nb on S: never A in b with { horizon = 1; step = 0.01; };
property later on S: never A in b with { horizon = 1.5; step = 0.01; };
""")
    at, later = check_file(path)
    assert at.verdict is not Verdict.PROVED, at.message
    assert later.verdict is Verdict.VIOLATED, later.message


def test_a_witness_after_the_horizon_is_no_violation(tmp_path):
    """b is entered at t = ln(1/(1 - 0.63578)) = 1.01 s, after the horizon of 1 s; with a
    coarse step the sets reach it early, and the late-guard shift of the witness moved
    its entry past the horizon, which was reported as a violation."""
    path = tmp_path / "late.hhv"
    path.write_text("""\
automaton A {
  state x;
  mode w { flow { der(x) = 1 - x; } inv { x <= 0.6357810204284766; } }
  mode b { flow { der(x) = 0; } }
  initial w { x in point(0); }
  edge w -> b when x >= 0.6357810204284766;
}
automaton C { state c; mode m { flow { der(c) = 1; } } initial m { c in point(0); } }
system S = A || C;
property nb on S: never A in b with { horizon = 1; step = 0.25; };
property al on S: always A in b implies A.x <= 0.1 with { horizon = 1; step = 0.25; };
""")
    for result in check_file(path):
        assert result.verdict is not Verdict.VIOLATED, (result.property, result.message)


@pytest.mark.parametrize("prop", [
    "always A in c implies A.x <= 1 with { horizon = 3; }",
    "never A in c and A.x >= 1 with { horizon = 3; }",
], ids=["always in c", "never in c"])
def test_a_witness_breaks_only_its_own_rows_where_they_apply(tmp_path, prop):
    """c needs x + y >= 1.1, which no run reaches: w's invariant x <= 1 ends the visit at
    x = 1. The property's row (x <= 1, or the row x < 1 that keeps a state out of the
    region) applies in c only, but it was waived in w too, so the witness flowed past
    x = 1 in w into c: a false violation (a third audit of 2026-12-17)."""
    path = tmp_path / "own_rows.hhv"
    path.write_text(f"""\
automaton A {{
  state x;
  state y;
  mode w {{ flow {{ der(x) = 1; der(y) = 0; }} inv {{ x <= 1; }} }}
  mode d {{ flow {{ der(x) = 0; der(y) = 0; }} }}
  mode c {{ flow {{ der(x) = 0; der(y) = 0; }} }}
  initial w {{ x in point(0); y in point(0); }}
  edge w -> d when x >= 1;
  edge w -> c when x + y >= 1.1;
}}
automaton C {{ state c; mode k {{ flow {{ der(c) = 1; }} }} initial k {{ c in point(0); }} }}
system S = A || C;
property p on S: {prop};
""")
    (result,) = check_file(path)
    assert result.verdict is not Verdict.VIOLATED, result.message


def test_a_never_region_of_several_rows_restates_no_invariant(tmp_path):
    """x <= 1 ends every run at t = 0.5, with y = 0.5: no state has x >= 1 and y >= 1.
    The row x < 1 that keeps a state out of the region is also the invariant, but a
    state leaves the region by breaking either row, so x <= 1 is no requirement here:
    the witness kept flowing past x = 1 and reported a violation at t = 1 (a fourth
    audit of 2026-12-17). Now the sets keep the invariant, and it is proved."""
    path = tmp_path / "two_rows.hhv"
    path.write_text("""\
automaton A {
  state x;
  state y;
  mode c { flow { der(x) = 1; der(y) = 1; } inv { x <= 1; } }
  initial c { x in point(0.5); y in point(0); }
}
automaton C { state k; mode m { flow { der(k) = 1; } } initial m { k in point(0); } }
system S = A || C;
property nv on S: never A in c and A.x >= 1 and A.y >= 1 with { horizon = 2; };
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.PROVED, result.message
