"""Command line: ``mechanet run|equations|analog|export-spice|reduce|check FILE``,
``mechanet derive mppt``.

Exit codes: 0 ok, 1 simulation failure (no convergence, Zeno), 2 bad input (syntax, semantics,
structure), 3 internal error (a bug: one line asking for a report; traceback with --debug).
"""
from __future__ import annotations

import argparse
import sys
import traceback
import warnings
from pathlib import Path

from .errors import InputError, InputWarning, SimulationError

EXIT_OK, EXIT_SIM, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def _parse_sets(items: list[str]) -> tuple[dict[str, float], dict[str, float]]:
    """--set name=value: top-level .param names, or runtime element parameters 'R1.r'."""
    from .netlist.quoting import clip, q

    params, runtime = {}, {}
    for item in items or []:
        if "=" not in item:
            raise InputError(f"--set expects name=value, got {q(item)}")
        name, val = item.split("=", 1)
        if not name.strip():
            raise InputError(f"--set {q(item)}: the name before '=' is empty",
                             hint="write --set NAME=VALUE, e.g. --set rval=2k")
        from .netlist.values import read_value

        try:
            qty = read_value(val.strip(), None, None, "param")
            num = qty.value if hasattr(qty, "value") else float(qty)
        except InputError as e:
            # keep read_value's reason (a non-ASCII digit, a unit clash), not only "not a number"
            raise InputError(f"--set {clip(name)}: {e.message}", hint=e.hint) from None
        (runtime if "." in name else params)[name.strip()] = float(num)
    return params, runtime


class _Progress:
    """A one-line progress bar on stderr (only on a terminal, and not with -q)."""

    def __init__(self, enabled: bool, label: str):
        self.enabled = enabled and sys.stderr.isatty()
        self.label = label

    def __call__(self, frac: float) -> None:
        if self.enabled:
            n = int(30 * frac)
            sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f} %")
            sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * (len(self.label) + 42) + "\r")
            sys.stderr.flush()


def _periodic_args(args) -> dict:
    """--periodic PERIOD|auto [--periodic-tol TOL] [--periodic-max N] [--periodic-keep K]: the
    periodic keywords of Model.tran, overriding the netlist's .options (None = not given)."""
    kw = {}
    if args.periodic is not None:
        text = args.periodic.strip()
        if text.lower() == "auto":
            kw["periodic"] = "auto"
        else:
            from .netlist.values import read_value

            try:
                q = read_value(text, None, None, "param")
                kw["periodic"] = float(q.value if hasattr(q, "value") else q)
            except InputError:
                raise InputError(f"--periodic: '{text}' is neither a period in s nor auto")
            if not kw["periodic"] > 0:
                raise InputError(f"--periodic {text}: the period must be > 0")
    for name in ("periodic_tol", "periodic_max", "periodic_keep"):
        v = getattr(args, name)
        if v is not None:
            kw[name] = v
    return kw


def _share(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not 0 <= v < 1:
        raise argparse.ArgumentTypeError(f"{text} must be in [0, 1)")
    return v


def _fraction(text: str) -> float:
    """A relative tolerance: a number in (0, 1)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not 0 < v < 1:
        raise argparse.ArgumentTypeError(f"{text} must be in (0, 1)")
    return v


def _positive(kind, low=None):
    def conv(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        if (low is None and not v > 0) or (low is not None and v < low):
            raise argparse.ArgumentTypeError(
                f"{text} must be {'> 0' if low is None else f'>= {low}'}")
        return v
    return conv


def _check_input_file(name: str) -> None:
    """The netlist argument names a readable file (not nothing, not a directory)."""
    from .netlist.quoting import qpath

    if not name.strip():
        raise InputError("the netlist argument is empty", hint="give a netlist file (.cir)")
    p = Path(name)
    if not p.exists():
        raise InputError(f"no such file: {qpath(name)}")
    if p.is_dir():
        raise InputError(f"{qpath(name)} is a directory, not a netlist file",
                         hint="give a netlist file (.cir)")


# Options naming a file or directory to write, by argparse dest: an empty value is refused for
# all of them (an empty -o would otherwise become the default name, or stdout, silently).
_OUTPUT_OPTIONS = {"output": "-o", "plot": "--plot", "json": "--json", "report": "--report",
                   "apply": "--apply"}


def _output_arg(text: str | None, what: str = "-o") -> Path | None:
    """An output option's value: None when not given; an empty one is refused (it would
    silently become the default name)."""
    if text is None:
        return None
    if not text.strip():
        raise InputError(f"{what} '': empty file name",
                         hint=f"leave {what} out for the default name, or give a file name")
    return Path(text)


def cmd_run(args) -> int:
    from .outputs import check_output, check_plot_path, retire

    # Where the results go is checked before the netlist is even parsed (and before sympy is
    # imported): a bad -o or --plot is refused at once (exit 2), not found after a long run.
    netlist = Path(args.file)
    given = _output_arg(args.output)
    out = check_output(given if given is not None else netlist.with_suffix(".csv"),
                       "-o" if given is not None else "the CSV (default -o)")
    plot_base = check_plot_path(args.plot) if args.plot else None
    for what, target in (("-o", out), ("--plot", plot_base)):
        if target is not None and target.resolve() == netlist.resolve():
            raise InputError(f"{what} {target}: that is the netlist itself",
                             hint="give another file name")
    if plot_base is not None and plot_base.resolve() == out.resolve():
        raise InputError(f"--plot {plot_base}: the same file as the CSV (-o {out})")
    from . import api
    from .reports.csvout import write_csv
    from .reports.measure import evaluate, format_measures, write_json

    params, runtime = _parse_sets(args.set)
    model = api.load(args.file, params, jit=True if args.jit else None)
    for k, v in runtime.items():
        model.set(k, v)
    circuit = model.circuit
    tran_kw = _periodic_args(args)
    if tran_kw and not any(a.kind == "tran" for a in circuit.analyses):
        raise InputError("--periodic options need a .tran analysis in the netlist",
                         hint="add e.g. '.tran 1u 1' (tstop bounds the periodic run)")
    # The files of this run, one set per analysis.  If it fails from here on they are all
    # removed: an earlier run's CSV or .meas.json under these names would be taken for this
    # run's result.
    many = len(circuit.analyses) > 1
    csvs = [out.with_name(f"{out.stem}.{k + 1}.{an.kind}{out.suffix}") if many else out
            for k, an in enumerate(circuit.analyses)]
    plots = [] if plot_base is None else [
        plot_base.with_name(f"{plot_base.stem}.{k + 1}{plot_base.suffix}") if many else
        plot_base for k in range(len(csvs))]
    planned = csvs + [c.with_suffix(".meas.json") for c in csvs] + plots
    written: list[Path] = []
    prog = _Progress(not args.quiet, netlist.name)
    try:
        results = model.run(progress=prog, **tran_kw)
        prog.done()
        if circuit.title and not args.quiet:
            print(f"Circuit: {circuit.title}")
        for k, res in enumerate(results):
            path = csvs[k]
            probes = circuit.probes or None
            write_csv(res, path, probes)
            written.append(path)
            if res.analysis == "op":
                for name in res.names:
                    print(f"{name} = {res[name][0]:.6g} {res.unit(name)}")
            meas = path.with_suffix(".meas.json")
            if res.analysis == "tran" and circuit.measures:
                values = evaluate(circuit.measures, res)
                print(format_measures(values))
                write_json(values, meas)
                written.append(meas)
            elif retire(meas):
                # measures of an earlier run beside this run's CSV would be read as this run's
                sys.stderr.write(f"note: removed stale {meas} from an earlier run (this run "
                                 "has no .meas results for it)\n")
            if res.energy is not None and not args.quiet:
                if args.energy:
                    print(res.energy.table())
                else:
                    e = res.energy
                    print(f"energy: supplied {e.supplied:.6g} J, dissipated {e.dissipated:.6g} "
                          f"J, stored {e.stored:+.6g} J, {e.balance_text()}")
            if not args.quiet:
                st = res.stats
                if st:
                    print(f"{res.analysis}: {st.get('steps', 0)} steps, {st.get('rejected', 0)} "
                          f"rejected, {st.get('events', 0)} switching events, "
                          f"{st.get('seconds', 0):.3g} s")
                per = st.get("periodic")
                if per:
                    state = "converged" if per["converged"] else "NOT converged"
                    print(f"periodic: {state} after {per['periods']} periods of "
                          f"{per['period']:.6g} s (residual {per['residual']:.3g}, tolerance "
                          f"{per['tol']:g}); kept {res.t[0]:.6g} .. {res.t[-1]:.6g} s")
                print(f"wrote {path}")
            if plot_base is not None:
                from .reports.plot import plot    # matplotlib only when a plot is asked for

                plot(res, plots[k], probes)
                written.append(plots[k])
                if not args.quiet:
                    print(f"wrote {plots[k]}")
    except BrokenPipeError:
        raise                   # the reader of stdout went away; the files are complete
    except (Exception, KeyboardInterrupt) as exc:
        prog.done()
        gone = retire(*planned)
        stale = [str(g) for g in gone if g not in written]
        ours = [str(g) for g in gone if g in written]
        notes = []
        if stale:
            notes.append(f"removed stale {', '.join(stale)} from an earlier run")
        if ours:
            notes.append(f"removed {', '.join(ours)}, written by this run before it failed")
        exc.mechanet_notes = notes          # printed by main() after the error itself
        raise
    return EXIT_OK


def cmd_equations(args) -> int:
    from . import api
    from .solvers import structure
    from .solvers.mna import assemble, format_equations

    circuit = api.parse(args.file)
    structure.check(circuit)
    system = assemble(circuit, structure.fixed_nodes(circuit))
    print(format_equations(system, latex=args.latex))
    return EXIT_OK


def cmd_analog(args) -> int:
    from . import api
    from .analogies.mobility import ELECTRICAL_ON_MECHANICAL, MOBILITY
    from .library import get

    circuit = api.parse(args.file)
    print(f"{'element':<16} {'mechanical':<14} {'value':<26} {'analog':<10} {'analog value'}")
    for el in circuit.elements.values():
        comp = get(el.kind)
        dom = circuit.node_domains.get(next((n for n in el.nodes if n != "0"), "0"),
                                       "electrical")
        a = MOBILITY.get(el.kind)
        if a is not None:
            if a.quantity in el.params or a.quantity.lower() in el.params:
                q = el.params.get(a.quantity, el.params.get(a.quantity.lower()))
                p = comp.param(a.quantity)
                unit = p.unit_text(dom) if p else ""
                val = f"{a.quantity} = {q:.6g} {unit}"
                av = f"{a.electrical} = {(1 / q if a.invert else q):.6g}"
            else:
                val = "(waveform)" if comp.source else "-"
                av = a.relation
            print(f"{el.name:<16} {el.kind:<14} {val:<26} {a.electrical:<10} {av}")
        elif el.letter and dom != "electrical":
            reading = ELECTRICAL_ON_MECHANICAL.get((el.letter.upper(), dom), dom)
            vals = ", ".join(f"{k} = {v:.6g}" for k, v in el.params.items())
            print(f"{el.name:<16} {reading:<14} {vals:<26} {el.letter:<10} (written as analog)")
    return EXIT_OK


def cmd_export(args) -> int:
    from .outputs import atomic_text, check_output

    if args.output:
        check_output(args.output, "-o", example="out.cir")
    from . import api
    from .reports.spice_export import export_spice

    text = export_spice(api.parse(args.file))
    if args.output:
        atomic_text(args.output, text)
    else:
        sys.stdout.write(text)
    return EXIT_OK


def cmd_reduce(args) -> int:
    """mechanet reduce FILE [-o OUT] [--explain] [--latex] [--keep NAME...]
    [--inertia-share S] [--check] [--json FILE]"""
    import json

    from .outputs import atomic_text, check_output

    # both outputs checked before the reduction (and --check's simulations) start
    for what, target, example in (("-o", args.output, "reduced.cir"),
                                  ("--json", args.json, "reduced.json")):
        if target:
            check_output(target, what, example)
    if args.output and args.json and Path(args.output).resolve() == Path(args.json).resolve():
        raise InputError(f"-o and --json name the same file ({args.output})")
    from . import api
    from .netlist.writer import write
    from .reduction import reduce_circuit
    params, _ = _parse_sets(args.set)
    circuit = api.parse(args.file, params)
    red = reduce_circuit(circuit, keep=args.keep or (), inertia_share=args.inertia_share)
    for w in red.warnings:
        sys.stderr.write(f"warning: {w}\n")
    header = ["* reduced by mechanet from " + Path(args.file).name + " (mechanet reduce)"]
    header += ["* " + l.text() + (f"  [{l.analog}]" if l.analog else "") for l in red.lumped]
    header += [f"* dropped {name}: {100 * share:.3g} % of the dominant reflected inertia"
               for name, share in red.dropped]
    text = write(red.circuit)
    title, _, body = text.partition("\n")
    text = title + "\n" + "\n".join(header) + "\n" + body
    if args.explain:
        print("steps:")
        for k, step in enumerate(red.steps, 1):
            print(f"  {k:2d}. {step}")
        print("lumped parameters:")
        for l in red.lumped:
            print("  " + l.text() + (f"  [{l.analog}]" if l.analog else ""))
        if args.latex:
            print("LaTeX:")
            for line in red.latex():
                print("  " + line)
    if args.output:
        atomic_text(args.output, text)
        if not args.quiet:
            print(f"wrote {args.output}")
    elif not args.explain:
        sys.stdout.write(text)
    summary = {"file": str(args.file), "inertia_share": args.inertia_share,
               "lumped": [{"element": l.element, "param": l.param, "formula": str(l.formula),
                           "value": l.value, "unit": l.unit, "origin": list(l.origin)}
                          for l in red.lumped],
               "dropped": [{"element": n, "share": s} for n, s in red.dropped],
               "warnings": red.warnings}
    if args.check:
        from .outputs import retire
        from .reduction.check import compare, report_lines

        try:
            comps = compare(circuit, red.circuit, jit=True if args.jit else None)
        except (Exception, KeyboardInterrupt) as exc:
            # the --json of an earlier reduction would be read as this one's check
            if args.json and retire(args.json):
                exc.mechanet_notes = [f"removed stale {args.json} from an earlier run"]
            raise
        for line in report_lines(comps):
            print(line)
        summary["check"] = [{"label": c.label, "signal": c.signal, "nrmse": c.nrmse,
                             "rms_original": c.rms_original, "rms_reduced": c.rms_reduced,
                             "rms_difference": c.rms_difference} for c in comps]
    if args.json:
        atomic_text(args.json, json.dumps(summary, indent=2))
    return EXIT_OK


def cmd_sweep(args) -> int:
    """mechanet sweep FILE --param NAME=start:stop:step|v1,v2,... [--param ...] [--jobs N]
    [--scheduler ADDRESS] [-o results.csv] [--jit] [-q]: the netlist's .tran and .meas at every
    point of the grid, one CSV row per point as it finishes; a rerun skips the points already
    in the CSV.  Exit 1 when a point failed (recorded, the sweep goes on; a worker process
    that dies costs its point a retry, a second death marks it failed), 2 for bad input."""
    from .sweeps import Grid, run_sweep

    grid = Grid.parse(args.param or [])
    s = run_sweep(args.file, grid, args.output, jobs=args.jobs, scheduler=args.scheduler,
                  jit=True if args.jit else None, progress=not args.quiet,
                  log=None if args.quiet else print)
    if not args.quiet:
        print(f"sweep: {s.computed} point(s) computed in {s.seconds:.3g} s; {s.failed} of "
              f"{s.total} failed; wrote {s.path}")
    if s.internal_errors:
        sys.stderr.write(f"internal error: {s.internal_errors} point(s) hit a bug in mechanet "
                         f"(their message column in {s.path} says where) -- please report it "
                         "with the netlist\n")
        return EXIT_INTERNAL
    return EXIT_SIM if s.failed else EXIT_OK


def cmd_check(args) -> int:
    from . import api
    from .solvers.transient import check_solvable

    model = api.load(args.file)
    if model.system.n:
        # the pencil check a run makes first: check accepts nothing that run calls singular
        check_solvable(model.system, model.kernels, model.values)
    if not args.quiet:
        print(f"{args.file}: ok")
    return EXIT_OK


def cmd_derive(args) -> int:
    """mechanet derive mppt [--latex]: the paper's speed-driven MPPT derivation (eqs. 11-17)
    with sympy, where its two-diode assumption fails, and the exact ideal-bridge optimum."""
    from .design.mppt import main_mppt

    sys.stdout.write(main_mppt(latex=args.latex))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="mechanet", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="mechanet: acausal netlist-based simulation of electromechanical systems "
                    "(SPICE-style netlists,\nmechanical parts through the mobility analogy, "
                    "exact switched-state solver).",
        epilog="exit codes: 0 ok, 1 simulation failure (no convergence, chatter, a failed "
               "sweep point),\n            2 bad input (printed as file:line:col: error: ...), "
               "3 internal error (a bug).\n'mechanet COMMAND --help' describes each command.")
    ap.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run the netlist's analyses (like ngspice -b)")
    p.add_argument("file", help="the netlist (.cir)")
    p.add_argument("-o", "--output", help="CSV file for the waveforms (default FILE.csv)")
    p.add_argument("--plot", help="PNG file for a plot of the probes")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a .param (NAME) or an element parameter (R1.r)")
    p.add_argument("--energy", action="store_true", help="print the per-component energy table")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print only results and errors (no progress, no summary)")
    p.add_argument("--jit", action="store_true",
                   help="compile kernels and the integrator with numba (cached on disk)")
    p.add_argument("--periodic", metavar="PERIOD|auto",
                   help="run period after period until two successive periods agree, keep "
                        "the last (tstop of .tran is the time limit); overrides .options "
                        "periodic=")
    p.add_argument("--periodic-tol", type=_fraction, metavar="TOL",
                   help="relative tolerance between successive periods (default 1e-3)")
    p.add_argument("--periodic-max", type=_positive(int, 2), metavar="N",
                   help="most periods to run (default 50)")
    p.add_argument("--periodic-keep", type=_positive(int, 1), metavar="K",
                   help="periods kept in the result (default 1)")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("equations", help="print the DAE built from the netlist")
    p.add_argument("file", help="the netlist (.cir)")
    p.add_argument("--latex", action="store_true", help="equations as LaTeX")
    p.set_defaults(func=cmd_equations)
    p = sub.add_parser("analog", help="print each mechanical element beside its analog")
    p.add_argument("file", help="the netlist (.cir)")
    p.set_defaults(func=cmd_analog)
    p = sub.add_parser("export-spice", help="write an ngspice netlist of the circuit")
    p.add_argument("file", help="the netlist (.cir)")
    p.add_argument("-o", "--output", help="write the netlist here (default: stdout)")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("reduce", help="rewrite the netlist into a smaller equivalent one")
    p.add_argument("file", help="the netlist (.cir)")
    p.add_argument("-o", "--output", help="reduced netlist (default: stdout)")
    p.add_argument("--explain", action="store_true",
                   help="print every step and the formula of each lumped parameter")
    p.add_argument("--latex", action="store_true", help="with --explain: formulas in LaTeX")
    p.add_argument("--keep", nargs="+", metavar="NAME", help="elements left as they are")
    p.add_argument("--inertia-share", type=_share, default=0.01, metavar="S",
                   help="drop inertias below this share of the dominant reflected one "
                        "(default 0.01)")
    p.add_argument("--check", action="store_true",
                   help="simulate both netlists and print force and phase-voltage NRMSE")
    p.add_argument("--json", metavar="FILE", help="write lumped values (and the check) as JSON")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a .param")
    p.add_argument("--jit", action="store_true", help="compile the check's simulations")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print only results and errors (no progress, no summary)")
    p.set_defaults(func=cmd_reduce)
    p = sub.add_parser("sweep", help="run the netlist over a parameter grid, one CSV row "
                                     "per point (restartable, parallel)")
    p.add_argument("file", help="the netlist (.cir)")
    p.add_argument("--param", action="append", required=True, metavar="NAME=SPEC",
                   help="a top-level .param (rval) or element parameter (R1.r) and its "
                        "values: start:stop:step (end included) or v1,v2,...; repeat for a "
                        "Cartesian grid (the last --param varies fastest)")
    p.add_argument("-o", "--output", help="results CSV (default FILE.sweep.csv); points "
                                          "already in it are skipped")
    p.add_argument("--jobs", type=_positive(int, 1), metavar="N",
                   help="local worker processes (default: the number of CPUs; 1 runs in "
                        "this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the points on an existing Dask cluster (tcp://host:port; needs "
                        "mechanet[dask])")
    p.add_argument("--jit", action="store_true",
                   help="compile kernels and the integrator with numba (cached on disk)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("check", help="parse, elaborate, check structure and compile")
    p.add_argument("file", help="the netlist (.cir)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print only results and errors (no progress, no summary)")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("derive", help="print a design derivation (sympy) with its numbers")
    p.add_argument("what", choices=["mppt"],
                   help="mppt: speed-driven MPPT voltage coefficient (paper eqs. 9-17) and "
                        "the exact ideal-bridge optimum")
    p.add_argument("--latex", action="store_true", help="formulas and text as LaTeX")
    p.set_defaults(func=cmd_derive)
    from .cli_identify import register

    register(sub)
    return ap


def _show_warning(message, category, filename, lineno, file=None, line=None):
    text = str(message) if isinstance(message, InputWarning) else f"warning: {message}"
    sys.stderr.write(text + "\n")


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit code.  As the program (``argv`` None: the
    ``mechanet`` script, ``python -m mechanet``), SIGTERM unwinds like Ctrl-C while the
    command runs; called with an argument list (from Python) the host's signal handling is
    left alone."""
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:
        return EXIT_INPUT if e.code else EXIT_OK
    import contextlib

    from .procs import Terminated, sigterm_raises

    def notes(e: BaseException) -> None:
        # what a command did about the failure (e.g. stale outputs removed), after the error
        for line in getattr(e, "mechanet_notes", None) or ():
            sys.stderr.write(f"note: {line}\n")

    old = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        # SIGTERM unwinds like Ctrl-C: worker processes are stopped, partial outputs removed
        with sigterm_raises() if argv is None else contextlib.nullcontext():
            if hasattr(args, "file"):
                _check_input_file(args.file)
            for dest, flag in _OUTPUT_OPTIONS.items():
                _output_arg(getattr(args, dest, None), flag)
            return args.func(args)
    except InputError as e:
        sys.stderr.write(str(e) + "\n")
        notes(e)
        return EXIT_INPUT
    except SimulationError as e:
        sys.stderr.write(str(e) + "\n")
        notes(e)
        return EXIT_SIM
    except KeyboardInterrupt as e:
        sys.stderr.write(("terminated (SIGTERM)" if isinstance(e, Terminated) else
                          "interrupted") + "\n")
        notes(e)
        return EXIT_SIM
    except BrokenPipeError:
        # the reader went away (`mechanet ... | head`): not an error of ours or the user's
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception as e:  # noqa: BLE001 - the one place that turns bugs into exit code 3
        if args.debug:
            traceback.print_exc()
        sys.stderr.write(f"internal error: {type(e).__name__}: {e} -- this is a bug in mechanet; "
                         "please report it with the netlist (rerun with --debug for the "
                         "traceback)\n")
        notes(e)
        return EXIT_INTERNAL
    finally:
        warnings.showwarning = old


if __name__ == "__main__":
    sys.exit(main())
