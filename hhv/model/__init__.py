"""The typed model: hybrid automata H = (V, X, U, Y, f, Init, Inv, E, Guard, Reset, h),
systems composed of them, and properties over systems.

Every object here is immutable and has been checked by elaboration: names are
resolved, shapes agree and declared units are consistent.
"""

from hhv.model.automaton import (
    Conjunction,
    DiscreteCondition,
    Disturbance,
    Edge,
    EventPort,
    Flow,
    HybridAutomaton,
    InitialCondition,
    LinearConstraint,
    Mode,
    SetMembership,
    SignalPort,
    StateVector,
)
from hhv.model.expr import AffineForm, Expr, VarKind
from hhv.model.property import ModePredicate, Property, PropertyKind
from hhv.model.system import Connection, Model, System
from hhv.model.units import Unit

__all__ = [
    "AffineForm", "Conjunction", "Connection", "DiscreteCondition", "Disturbance", "Edge",
    "EventPort", "Expr", "Flow", "HybridAutomaton", "InitialCondition", "LinearConstraint",
    "Mode", "ModePredicate", "Model", "Property", "PropertyKind", "SetMembership",
    "SignalPort", "StateVector", "System", "Unit", "VarKind",
]
