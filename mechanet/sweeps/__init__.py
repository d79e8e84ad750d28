"""Parameter sweeps: ``mechanet sweep FILE --param NAME=start:stop:step ...``.

    from mechanet.sweeps import Grid, run_sweep, load_results
    grid = Grid.parse(["rval=1k:3k:1k", "C1.c=1u,2u"])
    run_sweep("examples/rc_step.cir", grid, "rc.sweep.csv", jobs=2)
    table = load_results("rc.sweep.csv", grid)     # {column: numpy array}, grid order
    table["vend"], table.units["vend"]

See :mod:`mechanet.sweeps.grid` (grid syntax, keys) and :mod:`mechanet.sweeps.runner`
(per-point quantities, CSV format, restart, executors).
"""
from .grid import Axis, Grid, format_value, parse_axis, range_values
from .runner import (ENERGY_COLUMNS, STATUS_COLUMNS, SweepJob, SweepSummary, SweepTable,
                     compute_point, load_results, rebind, run_sweep, structure_signature)

__all__ = ["Axis", "Grid", "format_value", "parse_axis", "range_values", "ENERGY_COLUMNS",
           "STATUS_COLUMNS", "SweepJob", "SweepSummary", "SweepTable", "compute_point",
           "load_results", "rebind", "run_sweep", "structure_signature"]
