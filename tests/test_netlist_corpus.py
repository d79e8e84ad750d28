"""Malformed netlists (tests/corpus/bad/*.cir): each must fail with an InputError at the line
and column, and with the words, its header ``* expect: line=N col=C words="..."`` names."""
from __future__ import annotations

import glob
import os
import re
import warnings

import pytest

from mechanet.errors import InputError
from mechanet.netlist import load

HERE = os.path.dirname(os.path.abspath(__file__))
BAD = sorted(glob.glob(os.path.join(HERE, "corpus", "bad", "*.cir")))
HEADER = re.compile(r'^\* expect: line=(\d+) col=(\d+) words="([^"]*)"')


def expectation(path: str) -> tuple[int, int, str]:
    with open(path, encoding="utf-8") as f:
        m = HEADER.match(f.readline())
    assert m, f"{path}: first line must be * expect: line=N col=C words=\"...\""
    return int(m.group(1)), int(m.group(2)), m.group(3)


def test_corpus_is_large_enough():
    assert len(BAD) >= 30


@pytest.mark.parametrize("path", BAD, ids=[os.path.basename(p) for p in BAD])
def test_bad_netlist(path):
    line, col, words = expectation(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InputError) as e:
            load(path)
    err = e.value
    assert err.loc is not None, str(err)
    assert (err.loc.line, err.loc.col) == (line, col), str(err)
    assert err.loc.file == path, str(err)
    assert words in err.message, str(err)


@pytest.mark.parametrize("path", BAD, ids=[os.path.basename(p) for p in BAD])
def test_bad_netlist_cli_exit_code(path, capsys):
    """The CLI prints file:line:col: error: ... and exits 2, never a traceback."""
    from mechanet.cli import main

    line, col, words = expectation(path)
    assert main(["check", path]) == 2
    err = capsys.readouterr().err
    assert f"{path}:{line}:{col}: error:" in err, err
    assert words in err
    assert "Traceback" not in err and "internal error" not in err
