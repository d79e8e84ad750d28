"""CLI fuzzer, long run: N seeded mutants of the bundled examples, case files and command lines
through the real ``mechanet.cli.main`` (forked children, see tests/fuzz/runner.py).

    python benchmarks/bench_fuzz.py --seed 1 --count 1500 --jobs 2 --timeout 20 --out fuzz-out

prints the exit-code table (all mutants and per family), the distinct causes of the bad ones
(exit 3, timeout, signal crash, traceback, exit 2 without ``file:line:col``) with their innermost
mechanet frame, and writes each bad mutant to ``OUT/<problem>/<name>/`` (its files, ``cmd.sh``
to reproduce it, stdout, stderr, the ``--debug`` traceback of an exit 3, ``info.json``) and
``OUT/summary.json``.  Mutant k of seed s is the same text on every run (``--src`` picks the
checkout the examples are read from; the mechanet under test is whatever ``import mechanet``
finds, e.g. ``PYTHONPATH=/other/checkout``).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from fuzz import mutate, runner  # noqa: E402


def warm_list(corpus: mutate.Corpus, profile: str, families: set[str]):
    """Pristine base commands run once in the parent (their kernels are then inherited)."""
    warm = []
    targets = (mutate.QUICK_RUN_TARGETS if profile == "quick" else corpus.run_targets)
    names = list(targets) + ([] if profile == "quick" else corpus.other_targets)
    for t in names:
        warm.append((["check", "-q", t], corpus.netlist_files(t)))
    if families & {"toml", "csv", "argv"}:
        case = mutate.QUICK_CASES[0] if profile == "quick" else sorted(corpus.cases)[0]
        files, tname, _ = corpus.case_files(case)
        warm.append((["compare", mutate.CASE_NETLIST, "--case", tname], files))
    return warm


def save_bad(out: Path, o: runner.Outcome, m: mutate.Mutant, debug: runner.Outcome | None):
    d = out / o.problems[0] / o.name
    if d.exists():
        shutil.rmtree(d)
    runner.write_files(d / "files", m.files)
    (d / "cmd.sh").write_text("#!/bin/sh\n# reproduce: sh cmd.sh (runs in files/)\ncd \"$(dirname "
                              "\"$0\")/files\" && " + m.command_line() + "\n")
    (d / "stderr.txt").write_text(o.stderr)
    (d / "stdout.txt").write_text(o.stdout)
    info = o.to_json()
    info.pop("stderr"), info.pop("stdout")
    info["signature"] = runner.signature(o)
    info["innermost"] = runner.innermost_mechanet_frame(
        (debug.stderr if debug else "") + "\n" + o.stderr) or o.raised_at
    info["digest"] = m.digest()
    if debug is not None:
        (d / "traceback.txt").write_text(debug.stderr)
    (d / "info.json").write_text(json.dumps(info, indent=1))
    return info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=1500)
    ap.add_argument("--start", type=int, default=0, help="first mutant index (default 0)")
    ap.add_argument("--jobs", type=int, default=2, help="children at once (default 2)")
    ap.add_argument("--timeout", type=float, default=20.0, help="wall seconds per mutant")
    ap.add_argument("--out", default=None, help="directory for bad mutants and summary.json")
    ap.add_argument("--src", default=None, help="checkout whose examples are mutated "
                                                "(default: this one)")
    ap.add_argument("--profile", choices=sorted(mutate.FAMILIES), default="full")
    ap.add_argument("--family", default=None,
                    help="only these families, comma-separated (" + ",".join(
                        mutate.FAMILIES["full"]) + ")")
    ap.add_argument("--no-warm", action="store_true", help="do not pre-compile pristine "
                                                           "circuits in the parent")
    ap.add_argument("-q", "--quiet", action="store_true")
    args = ap.parse_args(argv)

    corpus = mutate.Corpus(args.src)
    fams = set(args.family.split(",")) if args.family else set(mutate.FAMILIES[args.profile])
    out = Path(args.out) if args.out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    r = runner.Runner(timeout=args.timeout, jobs=args.jobs)
    t0 = time.time()
    r.prepare([] if args.no_warm else warm_list(corpus, args.profile, fams))
    print(f"mechanet under test: {r.mechanet_file}")
    print(f"examples from: {corpus.root}; seed {args.seed}, mutants {args.start}.."
          f"{args.start + args.count - 1}, profile {args.profile}, timeout {args.timeout:g} s, "
          f"jobs {args.jobs}; warm-up {r.warm_seconds:.1f} s", flush=True)

    def selected():
        k = args.start
        n = 0
        while n < args.count:
            m = mutate.make_mutant(corpus, args.seed, k, args.profile)
            k += 1
            if m.family in fams:
                n += 1
                yield m

    mutants: dict[str, mutate.Mutant] = {}
    done = []

    def on_result(o, m):
        done.append(o)
        if o.bad:
            mutants[o.name] = m
        if not args.quiet and (len(done) % 50 == 0 or o.bad):
            el = time.time() - t0
            flag = f"  {o.name} {'/'.join(o.problems)}: {runner.signature(o)[:100]}" if o.bad \
                else ""
            print(f"[{len(done)}/{args.count} {el:.0f} s]{flag}", file=sys.stderr, flush=True)

    interrupted = None
    try:
        results = r.run(selected(), on_result)
    except (Exception, KeyboardInterrupt) as e:  # noqa: BLE001 - report what was run
        import traceback

        traceback.print_exc()
        interrupted = f"{type(e).__name__}: {e}"
        results = done
    wall = time.time() - t0
    # the --debug traceback of every exit 3 (cheap: one more child each)
    debug: dict[str, runner.Outcome] = {}
    again = [replace(mutants[o.name], argv=["--debug"] + mutants[o.name].argv)
             for o in results if o.status == "internal"]
    for o in r.run(again):
        debug[o.name] = o
    infos = []
    for o in results:
        if o.bad and out:
            infos.append(save_bad(out, o, mutants[o.name], debug.get(o.name)))
    print()
    if interrupted:
        print(f"INTERRUPTED after {len(results)} mutants: {interrupted}")
    print(f"seed {args.seed}, {len(results)} mutants, timeout {args.timeout:g} s, jobs "
          f"{args.jobs}: {wall:.0f} s wall ({wall / max(1, len(results)):.2f} s per mutant)")
    print(runner.format_table(results))
    print()
    grp = runner.groups(results)
    print(f"{sum(len(v) for _, v in grp)} bad mutants in {len(grp)} groups:")
    for sig, os_ in grp:
        ex = os_[0]
        inner = runner.innermost_mechanet_frame(
            (debug[ex.name].stderr if ex.name in debug else "") + "\n" + ex.stderr) or (
            f"{ex.raised_at} (raised the InputError)" if ex.raised_at else None)
        print(f"{len(os_):5d}  {sig}")
        print(f"       e.g. {ex.name} [{ex.family}] {'; '.join(ex.ops)[:110]}")
        print(f"            {mutants[ex.name].command_line()[:110]}"
              + (f"\n            innermost: {inner}" if inner else ""))
    if out:
        summary = {"seed": args.seed, "count": len(results), "start": args.start,
                   "profile": args.profile, "timeout": args.timeout, "jobs": args.jobs,
                   "wall_s": wall, "mechanet": r.mechanet_file, "interrupted": interrupted, "src": str(corpus.root),
                   "table": runner.table(results),
                   "groups": [{"signature": s, "count": len(v), "mutants": [o.name for o in v]}
                              for s, v in grp],
                   "outcomes": [{k: v for k, v in o.to_json().items()
                                 if k not in ("stdout", "stderr", "probes")}
                                for o in results]}
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
        (out / "table.txt").write_text(runner.format_table(results) + "\n")
        print(f"\nwrote {len(infos)} bad mutant(s) and summary.json to {out}")
    r.close()
    return 1 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
