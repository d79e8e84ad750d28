"""Reports on simulation results: ``.meas`` evaluation, CSV, plots, and SPICE export."""
from .measure import MeasureValues, evaluate, format_measures, write_json

__all__ = ["evaluate", "format_measures", "write_json", "MeasureValues"]
