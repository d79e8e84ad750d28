"""Equations and numerics: MNA assembly (sympy), structure checks, compiled kernels, the
switched-state transient solver, operating point and DC sweep."""
from .analysis import Model
from .result import EnergyReport, Result

__all__ = ["Model", "Result", "EnergyReport"]
