"""Model reduction: netlist-to-netlist graph rules with symbolic formulas (``rules``) and the
equivalence check that simulates both netlists (``check``)."""
from .rules import Lumped, Reduction, reduce_circuit

__all__ = ["Lumped", "Reduction", "reduce_circuit"]
