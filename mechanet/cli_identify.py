"""The model-versus-measurement commands of the CLI: ``compare``, ``fit``, ``diagnose``.

Exit codes as everywhere: 0 ok, 1 a simulation failed, 2 bad input (netlist, case file, data,
options), 3 a bug in mechanet.  Output paths are checked before any work starts (a missing
directory, a directory where a file is to go) and every file is written atomically
(``mechanet.outputs``); a fit's checkpoint is bound to its inputs (``--restart`` discards it).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from .errors import InputError
from .outputs import atomic_text, check_output

EXIT_OK = 0


def _check_dir(path: str | None, what: str) -> Path | None:
    """A report directory: existing, or to be created inside an existing one; checked
    before any work starts (InputError otherwise)."""
    if path is None:
        return None
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{what} {path}: is a file, not a directory",
                         hint="give a directory for the report's files")
    check_output(p / "report.json" if p.is_dir() else p, what)
    return p


def _cases(paths: list[str]) -> list:
    from .measure.case import load_case

    if not paths:
        raise InputError("give at least one measurement case: --case FILE.toml")
    return [load_case(p) for p in paths]


def _weights(text: str | None) -> dict[str, float]:
    """``force=0.5,voltage=0.5`` -> weights of eq. (8)."""
    w = {"force": 0.5, "voltage": 0.5}
    if not text:
        return w
    for part in text.split(","):
        if "=" not in part:
            raise InputError(f"--weights '{text}': expected force=b1,voltage=b2")
        k, v = (s.strip() for s in part.split("=", 1))
        if k not in w:
            raise InputError(f"--weights: unknown term '{k}'", hint="terms: force, voltage")
        try:
            w[k] = float(v)
        except ValueError:
            raise InputError(f"--weights: '{v}' is not a number") from None
        if not w[k] >= 0:
            raise InputError(f"--weights: {k} must be >= 0")
    return w


def cmd_compare(args) -> int:
    """mechanet compare NETLIST --case C... [--report DIR] [--set NAME=VALUE] [--weights ...]
    [--metric ...]: the text summary on stdout; plots and compare.json with --report."""
    from .identify.compare import compare_cases, simulations_needed, write_report
    from .sweeps.runner import SweepProgress

    outdir = _check_dir(args.report, "--report")
    weights, fixed = _weights(args.weights), _sets(args.set)
    cases = _cases(args.case)
    bar = SweepProgress(simulations_needed(cases), 0, not args.quiet, label="compare",
                        noun="simulations")
    try:
        report = compare_cases(args.file, cases, weights=weights, fixed=fixed, jit=True,
                               metric=args.metric,
                               progress=lambda done, total: bar.update(done))
    finally:
        bar.close()
    sys.stdout.write(report.text() + "\n")
    if outdir is not None:
        written = write_report(report, outdir)
        if not args.quiet:
            print(f"wrote {len(written)} file(s) to {args.report}")
    return EXIT_OK


def _sets(items: list[str] | None) -> dict[str, float]:
    from .sweeps.grid import read_number

    out = {}
    for s in items or []:
        if "=" not in s:
            raise InputError(f"--set '{s}': expected NAME=VALUE")
        k, v = s.split("=", 1)
        out[k.strip().lower()] = read_number(v, s, "--set")
    return out


def cmd_fit(args) -> int:
    """mechanet fit NETLIST --case C... --free NAME=lo:hi ... [--pop 30 --iters 200 --seed S]
    [--weights force=b1,voltage=b2] [--jobs N | --scheduler ADDRESS] [--polish] [-o fit.json]."""
    from .identify.fit import fit, write_outputs
    from .identify.objective import FreeParam, Problem
    from .sweeps.runner import SweepProgress

    out = Path(args.output or Path(args.file).with_suffix(".fit.json").name)
    ckpt = out.with_name(out.name + ".ckpt")
    for path in (out, out.with_suffix(".cir"), out.with_suffix(".history.png"), ckpt):
        check_output(path, "-o")        # before anything is simulated
    if not args.free:
        raise InputError("give the parameters to identify: --free NAME=lo:hi ...")
    free = [FreeParam.parse(s) for s in args.free]
    names = [f.name for f in free]
    if len(set(names)) != len(names):
        raise InputError("--free names a parameter twice")
    problem = Problem(args.file, _cases(args.case), free, weights=_weights(args.weights),
                      fixed=_sets(args.set), jit=True, metric=args.metric)
    bar = SweepProgress(args.iters, 0, not args.quiet, label="fit", noun="iterations")

    def progress(it, total, best):
        bar.update(it, note=f"best {best:.4g}")
    try:
        res = fit(problem, pop=args.pop, iters=args.iters, seed=args.seed, jobs=args.jobs,
                  scheduler=args.scheduler, checkpoint=ckpt, polish=args.polish,
                  progress=progress, restart=args.restart,
                  resume_hint=f"rerun with --restart to start fresh, or choose another -o "
                              f"than {out}")
    finally:
        bar.close()
    written = write_outputs(problem, res, out)
    if not args.quiet:
        print(res.summary())
        if res.identifiability.get("table"):
            print(res.identifiability["table"])
        print("wrote " + ", ".join(str(p) for p in written) + f" (checkpoint {ckpt})")
    return EXIT_OK


def cmd_diagnose(args) -> int:
    """mechanet diagnose NETLIST --case C... [--fit fit.json] [--candidates K,...] [--apply OUT]
    [--report DIR] [--json FILE] [--refit N]."""
    from .diagnose.engine import diagnose
    from .diagnose.report import write_report

    outdir = _check_dir(args.report, "--report")
    if args.json:
        check_output(args.json, "--json")
    if args.apply:
        check_output(args.apply, "--apply")
    only = [s.strip() for s in args.candidates.split(",")] if args.candidates else None
    d, base_text = diagnose(args.file, _cases(args.case), fit_json=args.fit, only=only,
                            refit=args.refit, jit=True, weights=None if not args.weights
                            else _weights(args.weights),
                            log=None if args.quiet else (lambda s: print(s, file=sys.stderr)),
                            metric=args.metric)
    print(d.table())
    print()
    print(d.verdict())
    if args.json:
        atomic_text(args.json, json.dumps(d.to_json(), indent=1))
    if outdir is not None:
        write_report(d, outdir)
    if args.apply:
        best = d.best
        if best is None:
            print(f"--apply: nothing to add; {args.apply} not written")
        else:
            from .identify.objective import set_params_in_text

            text = set_params_in_text(base_text, best.baseline_parameters) \
                if best.baseline_parameters else base_text
            atomic_text(args.apply, best.candidate.netlist(text, _short(best)))
            print(f"wrote {args.apply}: the netlist with {best.candidate.effect} added")
    return EXIT_OK


def _short(best) -> dict[str, float]:
    """The accepted effect's parameter values by short name (what Candidate.netlist takes):
    the fitted ones, and the trial value of a fixed constant (a contact stiffness)."""
    c = best.candidate
    return {p.name: best.parameters.get(p.name, p.trial) for p in c.params}


def _common(p, metric_default: str | None) -> None:
    """The arguments every model-versus-measurement command takes."""
    p.add_argument("file", help="the netlist (.cir) whose .param values are compared/fitted")
    p.add_argument("--case", nargs="+", action="extend", metavar="CASE.toml", required=True,
                   help="measurement case files (TOML + the CSV it names; docs/case-format.md); "
                        "several after one --case, or --case repeated")
    p.add_argument("--metric", choices=["eq8", "nrmse", "rms"], default=metric_default,
                   help="fitness: eq8 (the paper's: force waveform, voltage RMS), nrmse (both "
                        "waveforms), rms (both RMS values)"
                        + ("" if metric_default else "; default: the --fit result's"))


def register(sub) -> None:
    """Add the three commands to the CLI's subparsers."""
    from .cli import _positive

    metric_default = "eq8"
    p = sub.add_parser("compare", help="simulate measurement cases and compare: metrics, "
                                       "regimes, overlays, hysteresis")
    _common(p, metric_default)
    p.add_argument("--report", metavar="DIR", help="write PNG plots and compare.json here "
                   "(created if missing; its parent directory must exist)")
    p.add_argument("--weights", metavar="force=b1,voltage=b2",
                   help="eq. (8) weights (default 0.5, 0.5)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a top-level .param for every case; repeat")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress bar on stderr and no 'wrote' line (the comparison "
                        "itself is still printed)")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("fit", help="identify .param values from measurement cases "
                                   "(Equilibrium Optimizer, checkpointed, resumable)")
    _common(p, metric_default)
    p.add_argument("--free", action="append", metavar="NAME=lo:hi",
                   help="a top-level .param to identify and its bounds; repeat")
    p.add_argument("--pop", type=_positive(int, 5), default=30,
                   help="particles per iteration, at least 5 (the equilibrium pool holds the 4 "
                        "best and their mean); default 30")
    p.add_argument("--iters", type=_positive(int, 1), default=200,
                   help="iterations, at least 1; default 200 (a run costs pop x iters "
                        "simulations of every case)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the optimiser's random numbers; default 0 (the same seed and "
                        "inputs give the same result, bit for bit)")
    p.add_argument("--weights", metavar="force=b1,voltage=b2",
                   help="eq. (8) weights (default 0.5, 0.5: the paper's Table 2)")
    p.add_argument("--jobs", type=_positive(int, 1), default=1, metavar="N",
                   help="local worker processes evaluating the population (default 1)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="evaluate on a Dask cluster")
    p.add_argument("--polish", action="store_true",
                   help="finish with bounded least squares from the EO optimum")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="fix a .param for every case")
    p.add_argument("-o", "--output", metavar="fit.json",
                   help="result (default NETLIST.fit.json); the fitted netlist is written "
                        "beside it as .cir, the history plot as .history.png, the checkpoint "
                        "as .json.ckpt (the directory must exist)")
    p.add_argument("--restart", action="store_true",
                   help="discard the checkpoint beside -o and start afresh (without it, a "
                        "checkpoint of the same inputs is resumed and one of other inputs "
                        "refused)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress bar and no summary (errors and warnings still on stderr)")
    p.set_defaults(func=cmd_fit)
    metric_default = None          # the fit's metric
    p = sub.add_parser("diagnose", help="name the physical effect most likely missing "
                                        "from the model, from the fit residuals")
    _common(p, metric_default)
    p.add_argument("--fit", metavar="fit.json", help="baseline: a mechanet fit result (its "
                   "free parameters are refitted with each candidate)")
    p.add_argument("--candidates", metavar="K,...",
                   help="only these effects (stribeck, backlash, cogging, drag, li, vopen)")
    p.add_argument("--refit", type=_positive(int, 1), default=3,
                   help="refit this many of the best-screened candidates (3)")
    p.add_argument("--weights", metavar="force=b1,voltage=b2",
                   help="eq. (8) weights; default: the --fit result's, else 0.5, 0.5")
    p.add_argument("--apply", metavar="OUT.cir",
                   help="write the netlist with the accepted effect added")
    p.add_argument("--report", metavar="DIR", help="ranking.png and diagnosis.json here "
                   "(created if missing; its parent directory must exist)")
    p.add_argument("--json", metavar="FILE", help="the ranking as JSON (documented in README)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress lines on stderr")
    p.set_defaults(func=cmd_diagnose)


__all__ = ["register"]
