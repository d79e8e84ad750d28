"""mechanet: acausal, netlist-based modelling of electromechanical systems.

Data flows one way: netlist text -> parse -> elaborate -> Circuit -> sympy DAE ->
compiled kernels -> switched-state transient -> Result -> reports.
"""
__version__ = "0.1.0"
