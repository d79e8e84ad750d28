"""Every bundled example runs with `mechanet run` (exit 0, CSV with a units header), and the
other subcommands work on them."""
from __future__ import annotations

from pathlib import Path

import pytest

from mechanet.cli import main

EX = Path(__file__).resolve().parents[1] / "examples"
DECKS = sorted(EX.glob("*.cir"))


# Harvester decks simulate seconds of a 445 Hz generator: compiled (numba, cached for the
# session), they take about a second each instead of a minute.
LONG = ("harvester", "variant")


@pytest.mark.parametrize("deck", DECKS, ids=[d.name for d in DECKS])
def test_example_runs(deck, tmp_path, capsys):
    out = tmp_path / "out.csv"
    jit = ["--jit"] if deck.name.startswith(LONG) else []
    assert main(["run", *jit, str(deck), "-o", str(out)]) == 0
    header = out.read_text().splitlines()[0]
    assert header.startswith("time [s]")
    assert "balance error" in capsys.readouterr().out


def test_equations_and_analog(capsys):
    assert main(["equations", str(EX / "mass_spring_damper.cir")]) == 0
    text = capsys.readouterr().out
    assert "vel(body)" in text or "v(body)" in text
    assert "d/dt" in text
    assert main(["equations", "--latex", str(EX / "rc_step.cir")]) == 0
    assert "\\frac" in capsys.readouterr().out
    assert main(["analog", str(EX / "mass_spring_damper.cir")]) == 0
    text = capsys.readouterr().out
    assert "L = 8.33333e-07" in text      # spring 1.2 MN/m -> L = 1/k
    assert "C = 20" in text               # mass 20 kg -> C = 20
    assert "R = 0.0005" in text           # damper 2 kN*s/m -> R = 1/b
