"""Netlist text <-> Circuit: parser, parameter expressions, subcircuits, elaboration, writer."""
from .circuit import GROUND, Analysis, Circuit, Element, Measure, Waveform

__all__ = ["GROUND", "Analysis", "Circuit", "Element", "Measure", "Waveform"]
