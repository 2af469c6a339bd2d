"""Shared by the random soundness tests: stable planar systems with a disturbance, as
specs, and their simulated runs."""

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


@pytest.fixture
def planar():
    return Planar
