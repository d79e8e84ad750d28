"""Reports on simulation results: ``.meas`` evaluation, CSV, plots, and SPICE export.

matplotlib is imported only when plotting (:func:`plot`).
"""
from .csvout import interpolate, read_csv_result, write_csv
from .measure import MeasureValues, evaluate, format_measures, write_json
from .spice_export import SpiceNetlist, export_spice, export_spice_netlist

__all__ = ["evaluate", "format_measures", "write_json", "MeasureValues", "write_csv",
           "read_csv_result", "interpolate", "plot", "export_spice", "export_spice_netlist",
           "SpiceNetlist"]


def plot(result, path, probes=None, **kwargs):
    """See :func:`mechanet.reports.plot.plot` (imported lazily: matplotlib is slow to load)."""
    from .plot import plot as _plot
    return _plot(result, path, probes, **kwargs)
