"""Design calculations behind the harvester circuit (symbolic derivations, exact optima)."""
from .mppt import (ExactOptimum, Step, average_power, bridge_currents, conduction_segments,
                   derivation_steps, exact_closed_form, exact_optimum, format_steps, main_mppt,
                   three_diode_fraction, two_diode_result)

__all__ = ["ExactOptimum", "Step", "average_power", "bridge_currents", "conduction_segments",
           "derivation_steps", "exact_closed_form", "exact_optimum", "format_steps",
           "main_mppt", "three_diode_fraction", "two_diode_result"]
