"""The CLI fuzzer: seeded mutants of the bundled examples, case files and command lines
(:mod:`.mutate`), run through the real ``mechanet.cli.main`` in forked children and classified
by exit code, signal, timeout, traceback and error location (:mod:`.runner`).

Used by ``tests/test_fuzz_cli.py`` (a quick run) and ``benchmarks/bench_fuzz.py`` (a long run
that prints the exit-code table and keeps every bad mutant so it can be reproduced).
"""
