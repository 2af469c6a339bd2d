"""Shared by the random soundness tests: stable planar systems with a disturbance, and
planar states that switch between two flows, as specs, and their simulated runs."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp


class Planar:
    """x' = A x + [d; 0], d in [-bound, bound], from a box of half-width ``radius``
    around x0 (the spec's automaton P, with a second automaton C so that the system is
    a composition)."""

    def __init__(self, rng: np.random.Generator, decay: float, draw_x0, radius: float,
                 bound: float):
        """A is drawn until its eigenvalues' real parts are below -decay, then x0 =
        draw_x0(rng)."""
        while True:
            A = rng.normal(size=(2, 2))
            if np.linalg.eigvals(A).real.max() < -decay:
                break
        self.A, self.x0, self.radius, self.bound = A, draw_x0(rng), radius, bound

    def spec(self) -> str:
        A, x0, r = self.A, self.x0, self.radius
        return f"""\
automaton P {{
  state x (p, q);
  input disturbance d in box({-self.bound}, {self.bound});
  mode m {{ flow {{ der(x) = [{A[0, 0]:.6f}, {A[0, 1]:.6f}; {A[1, 0]:.6f}, {A[1, 1]:.6f}] * x
                          + [1; 0] * d; }} }}
  initial m {{ x in box([{x0[0] - r:.6f}; {x0[1] - r:.6f}],
                        [{x0[0] + r:.6f}; {x0[1] + r:.6f}]); }}
}}
automaton C {{ mode n {{ }} initial n {{ }} }}
system S = P || C;
"""

    def runs(self, rng: np.random.Generator, T: float, count: int = 20):
        """``count`` simulated runs up to T s, each from a random initial state with a
        random disturbance held for 0.25 s at a time: per run, the states at 51 points
        of every hold, as one (2, N) array."""
        for _run in range(count):
            x = self.x0 + rng.uniform(-self.radius, self.radius, size=2)
            states = []
            for t0 in np.arange(0.0, T, 0.25):
                d = rng.uniform(-self.bound, self.bound)
                t1 = min(t0 + 0.25, T)
                sol = solve_ivp(lambda _t, y, d=d: self.A @ y + np.array([d, 0.0]),
                                (t0, t1), x, dense_output=True, rtol=1e-10, atol=1e-12)
                states.append(sol.sol(np.linspace(t0, t1, 51)))
                x = sol.y[:, -1]
            yield np.hstack(states)


class Switching:
    """A planar state that switches between two affine flows of one stable A across a
    hysteresis band lo <= g.x <= hi, at any time inside a guard window of width w, with
    a small rotation M as the reset of one edge (the spec's automaton P):

        up:   x' = A x + b_up + [d; 0],   inv g.x <= hi,  edge up -> down when g.x >= hi - w
        down: x' = A x + b_down + [d; 0], inv g.x >= lo,  edge down -> up when g.x <= lo + w,
                                                             reset x := M x

    The flows' equilibria lie beyond the band, so each flow crosses it. ``speed``
    scales A and the flows' offsets (with the runs' disturbance holds and jump grid):
    at 60 a step of 0.01 s is stiff (delta rho(|A|) > 0.5), so each visit starts with
    the lead-in of the hybrid analysis."""

    lo, hi = 0.0, 1.0

    def __init__(self, rng: np.random.Generator, bound: float = 0.2, radius: float = 0.05,
                 speed: float = 1.0):
        while True:
            A = rng.normal(size=(2, 2))
            if np.linalg.eigvals(A).real.max() < -0.5:
                break
        A = speed * A
        self.speed = speed
        angle = rng.uniform(0, 2 * np.pi)
        g = np.array([np.cos(angle), np.sin(angle)])
        up = g * (self.hi + rng.uniform(0.5, 1.5)) + rng.normal(scale=0.3, size=2)
        down = g * (self.lo - rng.uniform(0.5, 1.5)) + rng.normal(scale=0.3, size=2)
        turn = rng.uniform(-0.1, 0.1)
        self.A, self.g, self.w = A, g, rng.uniform(0.05, 0.3)
        self.b_up, self.b_down = -A @ up, -A @ down
        self.M = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
        self.x0 = g * 0.5 + rng.normal(scale=0.2, size=2)
        while not self.lo + 0.1 < g @ self.x0 < self.hi - 0.1:
            self.x0 = g * 0.5 + rng.normal(scale=0.2, size=2)
        self.bound, self.radius = bound, radius

    def spec(self) -> str:
        def vector(v):
            return f"[{v[0]:.9f}; {v[1]:.9f}]"

        def matrix(X):
            return f"[{X[0, 0]:.9f}, {X[0, 1]:.9f}; {X[1, 0]:.9f}, {X[1, 1]:.9f}]"

        gx = f"{self.g[0]:.9f} * x.p + {self.g[1]:.9f} * x.q"
        A, x0, r = matrix(self.A), self.x0, self.radius
        return f"""\
automaton P {{
  state x (p, q);
  input disturbance d in box({-self.bound}, {self.bound});
  mode up {{ flow {{ der(x) = {A} * x + {vector(self.b_up)} + [1; 0] * d; }}
            inv {{ {gx} <= {self.hi}; }} }}
  mode down {{ flow {{ der(x) = {A} * x + {vector(self.b_down)} + [1; 0] * d; }}
              inv {{ {gx} >= {self.lo}; }} }}
  initial up {{ x in box({vector(x0 - r)}, {vector(x0 + r)}); }}
  edge up -> down when {gx} >= {self.hi - self.w:.9f};
  edge down -> up when {gx} <= {self.lo + self.w:.9f} reset {{ x := {matrix(self.M)} * x; }};
}}
automaton C {{ mode n {{ }} initial n {{ }} }}
system S = P || C;
"""

    def _flow(self, up: bool, d: float, t0: float, t1: float, x: np.ndarray, events=None):
        b = self.b_up if up else self.b_down
        return solve_ivp(lambda _t, y: self.A @ y + b + np.array([d, 0.0]), (t0, t1), x,
                         events=events, dense_output=True, rtol=1e-11, atol=1e-13)

    def _guard(self, up: bool, x: np.ndarray) -> bool:
        if up:
            return self.g @ x >= self.hi - self.w - 1e-12
        return self.g @ x <= self.lo + self.w + 1e-12

    def runs(self, rng: np.random.Generator, T: float, count: int = 15):
        """``count`` simulated runs up to T s (or a time-lock), each from a random
        initial state with a random disturbance held for 0.25 s at a time, each edge
        taken at a random point of a 0.01 s grid where its guard holds (a run's own
        chance per point, 5 to 50 %) or where the invariant ends: the states along each
        run, as one (2, N) array. The hold and the grid are divided by ``speed``."""
        hold, grid = 0.25 / self.speed, 0.01 / self.speed
        for _run in range(count):
            x = self.x0 + rng.uniform(-self.radius, self.radius, size=2)
            up, t, states = True, 0.0, [x[:, None]]
            chance = rng.uniform(0.05, 0.5)
            locked = False
            while t < T - 1e-12 and not locked:
                d = rng.uniform(-self.bound, self.bound)
                end = min(t + hold, T)
                while t < end - 1e-12 and not locked:
                    sign, level = (1.0, self.hi) if up else (-1.0, self.lo)

                    def bound_reached(_t, y, sign=sign, level=level):
                        return sign * (self.g @ y - level)
                    bound_reached.terminal, bound_reached.direction = True, 1
                    sol = self._flow(up, d, t, end, x, [bound_reached])
                    jump = sol.t[-1] if sol.status == 1 else None
                    for s in np.arange(t, sol.t[-1], grid)[1:]:
                        if self._guard(up, sol.sol(s)) and rng.uniform() < chance:
                            jump = s
                            break
                    stop = sol.t[-1] if jump is None else jump
                    states.append(sol.sol(np.linspace(t, stop, 41)))
                    x, t = sol.sol(stop), stop
                    if jump is None:
                        continue
                    after = x if up else self.M @ x
                    allowed = (self.g @ after >= self.lo) if up else (self.g @ after <= self.hi)
                    if self._guard(up, x) and allowed:
                        x, up = after, not up
                        states.append(x[:, None])
                    elif sol.status == 1:
                        locked = True            # the invariant ends with no edge allowed
            yield np.hstack(states)

    def replay(self, witness: dict) -> np.ndarray:
        """The state at a witness's time, simulated here from its initial state, jump
        times and disturbance, checking that each jump's guard holds where it is taken
        and that each mode's invariant holds on the way (independently of hhv)."""
        x = np.array(witness["initial_state"], dtype=float)
        # in the spec's box, whose corners are printed with 9 decimals
        assert np.all(np.abs(x - self.x0) <= self.radius + 1e-9)
        visits = witness["run"]
        ends = [float(v["from_s"]) for v in visits[1:]] + [float(witness["time_s"])]
        held = [(float(s["from_s"]), s["xi"][0]) for s in witness["disturbance"]]
        t = 0.0
        for j, visit in enumerate(visits):
            up = visit["mode"].startswith("(up")
            marks = sorted({t, ends[j]} | {s for s, _xi in held if t < s < ends[j]})
            for s0, s1 in zip(marks[:-1], marks[1:]):
                xi = [v for s, v in held if s <= s0 + 1e-12][-1]
                sol = self._flow(up, self.bound * xi, s0, s1, x)
                level = self.g @ sol.sol(np.linspace(s0, s1, 201))
                assert np.all(level <= self.hi + 1e-7) if up else np.all(level >= self.lo - 1e-7)
                x = sol.y[:, -1]
            t = ends[j]
            if j + 1 < len(visits):
                edge = self.hi - self.w if up else self.lo + self.w
                assert self._guard(up, x) or abs(self.g @ x - edge) < 1e-7
                x = x if up else self.M @ x
        return x


@pytest.fixture
def planar():
    return Planar


@pytest.fixture
def switching():
    return Switching
