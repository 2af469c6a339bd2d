"""Physical units: a scale to coherent SI and exponents of the base dimensions.

hhv stores every number in coherent SI units (m, s, rad, kg). A literal may
be written in any known unit (``15 [deg/s]``) and is converted on reading;
declared state and signal components must use coherent units, so that the
stored numbers mean what their unit says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Base dimensions, in the order of :attr:`Unit.powers`.
BASE = ("m", "s", "rad", "kg")


@dataclass(frozen=True)
class Unit:
    """A unit: ``value_in_SI = scale * value``; ``powers`` of m, s, rad, kg."""

    scale: float
    powers: tuple[int, int, int, int]

    def __mul__(self, other: "Unit") -> "Unit":
        return Unit(self.scale * other.scale,
                    tuple(a + b for a, b in zip(self.powers, other.powers)))

    def __pow__(self, n: int) -> "Unit":
        return Unit(self.scale ** n, tuple(a * n for a in self.powers))

    def inverse(self) -> "Unit":
        return self ** -1

    def same_dimension(self, other: "Unit") -> bool:
        return self.powers == other.powers

    @property
    def coherent(self) -> "Unit":
        """The coherent SI unit of the same dimension (scale 1)."""
        return Unit(1.0, self.powers)

    @property
    def is_coherent(self) -> bool:
        return math.isclose(self.scale, 1.0, rel_tol=1e-12)

    @property
    def is_dimensionless(self) -> bool:
        return self.powers == (0, 0, 0, 0)

    def __str__(self) -> str:
        num = [(b, p) for b, p in zip(BASE, self.powers) if p > 0]
        den = [(b, -p) for b, p in zip(BASE, self.powers) if p < 0]

        def show(b, p):
            return b if p == 1 else f"{b}^{p}"

        text = "*".join(show(b, p) for b, p in num) or "1"
        for b, p in den:
            text += "/" + show(b, p)
        if not self.is_coherent:
            text = f"{self.scale:g}*{text}"
        return text


DIMENSIONLESS = Unit(1.0, (0, 0, 0, 0))
METRE = Unit(1.0, (1, 0, 0, 0))
SECOND = Unit(1.0, (0, 1, 0, 0))
RADIAN = Unit(1.0, (0, 0, 1, 0))
KILOGRAM = Unit(1.0, (0, 0, 0, 1))

#: Every unit name the language knows.
KNOWN = {
    "m": METRE,
    "km": Unit(1000.0, METRE.powers),
    "cm": Unit(0.01, METRE.powers),
    "mm": Unit(0.001, METRE.powers),
    "ft": Unit(0.3048, METRE.powers),
    "s": SECOND,
    "ms": Unit(0.001, SECOND.powers),
    "min": Unit(60.0, SECOND.powers),
    "h": Unit(3600.0, SECOND.powers),
    "rad": RADIAN,
    "deg": Unit(math.pi / 180.0, RADIAN.powers),
    "kg": KILOGRAM,
    "g": Unit(0.001, KILOGRAM.powers),
    "N": Unit(1.0, (1, -2, 0, 1)),
    "Hz": Unit(1.0, (0, -1, 0, 0)),
}


def unit_from_factors(factors: list[tuple[str, int]]) -> Unit:
    """Multiply named units raised to powers; raises KeyError on an unknown name."""
    unit = DIMENSIONLESS
    for name, power in factors:
        unit = unit * KNOWN[name] ** power
    return unit
