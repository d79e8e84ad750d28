"""Seeded mutants of mechanet's own inputs: the bundled example netlists, the ``.lib`` files they
include, the measurement cases (TOML + CSV) and the command lines that use them.

A mutant is a set of files (relative paths -> bytes) and an ``argv`` for ``mechanet.cli.main``
that runs in the directory holding those files.  ``make_mutant(corpus, seed, k)`` is a pure
function of the corpus text, the seed, the index and the profile: mutant ``k`` of seed ``s`` is
always the same text (the random generator is seeded with the string ``"s:k:profile"``, which
``random.Random`` hashes with SHA-512, independent of ``PYTHONHASHSEED``).

Families (``Mutant.family``):

``token``  delete / duplicate / swap tokens, odd or extreme numbers, huge tokens, unknown or
           tied nodes, changed element letters, broken parentheses, braces and quotes;
``line``   delete, duplicate, move, swap, truncate, join lines, comment one out, drop
           ``.ends``/``.end``, insert an odd dot card;
``file``   empty, comments only, title only, BOM, CRLF, CR, non-UTF-8 bytes, NUL, tabs, the
           body repeated, upper case;
``lib``    any of the above applied to an included ``.lib`` (written beside the netlist, where
           ``.include`` finds it before the shipped one);
``toml``   case files: keys removed, renamed, retyped, odd values, unknown probes / drives /
           roles, broken syntax, extra tables;
``csv``    case data: a column zeroed, NaN samples, unsorted or repeated time, gaps, coarse
           sampling, one row, odd headers and units, ragged rows, huge values;
``argv``   pristine files, mutated command line: unknown options, bad ``--set``, ``--pop``,
           ``--jobs``, ``--periodic``, ``--plot`` extensions, ``-o`` into a missing directory
           or onto a directory, missing or wrong input files...

Every output path a mutant names is relative and inside its directory.  For ``argv`` mutants
``Mutant.blame`` lists the texts (option names, values) an exit-2 message may name instead of a
``file:line:col`` location.
"""
from __future__ import annotations

import hashlib
import random
import re
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# netlists cheap enough to simulate per mutant; the others are checked / reduced / printed
RUN_TARGETS = ("rc_step.cir", "rlc_series.cir", "mass_spring_damper.cir", "bridge_1ph.cir",
               "clutch_flywheel.cir", "gear_train.cir", "generator_bridge.cir")
QUICK_RUN_TARGETS = ("rc_step.cir", "rlc_series.cir", "mass_spring_damper.cir",
                     "clutch_flywheel.cir", "gear_train.cir", "bridge_1ph.cir")
CASE_NETLIST = "bench_fit.cir"
QUICK_CASES = ("stribeck/case3", "baseline/case2")

# family weights (percent-like) per profile
FAMILIES = {
    "full": {"token": 30, "line": 16, "file": 8, "lib": 6, "toml": 12, "csv": 12, "argv": 16},
    "quick": {"token": 30, "line": 16, "file": 8, "lib": 4, "toml": 12, "csv": 12, "argv": 18},
}

ODD_NUMBERS = ("0", "-1", "1e308", "-1e308", "1e-30", "nan", "inf", "-inf", "1+1", "--1",
               "\uff11", "\uff11k", "1e309", "1e-320", "0.0", "-0", "1.5.2", "1e", "0x10",
               "1_000", "\u0663", "1meg", "1e-300", "99999999999999999999999", "2g", "1F",
               "1kg", "30m", "{1/0}", "{0/0}", "{1e308*10}", "{undefined_p}", "1e+", ".", "-",
               "+", "e5", "1k2", "\u00b5", "1\u00b5", "{-1}", "1e-9", "1e9", "1e30", "1e-12")
ODD_NODES = ("nfz_unknown", "0", "gnd", "GND", "00", "-", "n.x", "a:b", "{x}", "(", "=")
ODD_CARDS = (
    ".tran 1e-30 1", ".tran 0 0", ".tran 1u 1 0 1e-30", ".tran -1 1", ".tran 1 1u",
    ".tran 1u 1e308", ".tran 1u 10m 0 1e-30", ".tran 1e-30 10m", ".tran 1u 1e-30",
    ".tran 1u 10m 1e308", ".tran 1u 10m 5m 1e-9", ".tran 1u 10m uic", ".options reltol=1e-30",
    ".options abstol=1e-300", ".options reltol=1", ".op", ".dc V1 0 1 0", ".dc V1 0 1 0.5", ".dc Vnope 0 1 0.1",
    ".options reltol=0", ".options abstol=-1", ".options method=bogus", ".options periodic=auto",
    ".options periodic=1e-30", ".options periodic=0", ".options nope=1", ".ic v(nfz)=1",
    ".ic v(out)=nan", ".meas tran mz AVG v(out) FROM=10 TO=20", ".meas tran mz MAX v(nope)",
    ".meas tran mz WHEN v(out)=1e9", ".meas tran mz FIND v(out) AT=1e9", ".param pi=3",
    ".param pi=3.141592653589793", ".param a={a}", ".param b={c} c={b}", ".param rval=0",
    ".include nofile.lib", ".include .", ".include", ".lib x", ".lib harvester_full.lib nope",
    ".end", ".ends", ".subckt s a b", ".model DX D(IS=0)", ".model DSW DSW(VF=-1 RON=-1)",
    ".print tran v(nfz)", ".print tran", ".save all", ".bogus 1 2", "+ 1 2 3",
    "V99 nfz nfz 1", "R99 nfz 0 1k", "C99 nfz 0 1e10", "L99 nfz 0 0", "I99 nfz 0 1",
    "Xz9 nfz mass m=0", "Xz9 nfz spring k=1", "Xz9 nfz 0 damper b=-1", "E99 a b c d 1",
    "B99 nfz 0 V={1/0}", "D99 nfz 0 DNOPE", "X99 a b nosuchsub", ".temp 27", ".global nfz")
HUGE = (1000, 100_000)

NUM_RE = re.compile(r"(?<![A-Za-z_\d.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
TOKEN_RE = re.compile(r"\S+")


@dataclass
class Mutant:
    seed: int
    index: int
    profile: str
    family: str
    target: str                     # the file mutated (or the command's netlist for argv)
    ops: list[str]                  # what was done, in order, readable
    argv: list[str]                 # for mechanet.cli.main, run in the mutant's directory
    files: dict[str, bytes]         # relative path -> content ('name/' = an empty directory)
    blame: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return f"s{self.seed}-k{self.index:05d}"

    def digest(self) -> str:
        h = hashlib.sha256()
        h.update(repr(self.argv).encode())
        for k in sorted(self.files):
            h.update(k.encode() + b"\0" + self.files[k] + b"\0")
        return h.hexdigest()[:16]

    def command_line(self) -> str:
        import shlex

        return "mechanet " + " ".join(shlex.quote(a) for a in self.argv)


class Corpus:
    """The pristine inputs, read once from ``root`` (default: this checkout)."""

    def __init__(self, root: str | Path | None = None):
        self.root = Path(root) if root else ROOT
        ex = self.root / "examples"
        self.netlists = {p.name: p.read_bytes() for p in sorted(ex.glob("*.cir"))}
        libdir = self.root / "mechanet" / "library" / "netlists"
        self.libs = {p.name: p.read_bytes() for p in sorted(libdir.glob("*.lib"))}
        self.includes = {}
        for name, data in self.netlists.items():
            inc = re.findall(rb"(?mi)^\s*\.(?:include|lib)\s+(\S+)", data)
            self.includes[name] = [i.decode() for i in inc if i.decode() in self.libs]
        self.cases: dict[str, tuple[bytes, str, bytes]] = {}
        for d in sorted((ex / "cases").iterdir()):
            if d.is_dir():
                for t in sorted(d.glob("*.toml")):
                    text = t.read_bytes()
                    m = re.search(rb'(?m)^data\s*=\s*"([^"]+)"', text)
                    csv = m.group(1).decode() if m else t.stem + ".csv"
                    self.cases[f"{d.name}/{t.stem}"] = (text, csv, (d / csv).read_bytes())
        if not self.netlists or not self.cases:
            raise FileNotFoundError(f"no examples under {ex}")
        self.run_targets = [t for t in RUN_TARGETS if t in self.netlists]
        self.other_targets = [t for t in self.netlists if t not in RUN_TARGETS]
        self.lib_users = {lib: [n for n, inc in self.includes.items() if lib in inc]
                          for lib in self.libs}

    def netlist_files(self, name: str) -> dict[str, bytes]:
        """The netlist and pristine copies of what it includes (so a mutant does not depend on
        the installed library's copies)."""
        files = {name: self.netlists[name]}
        for lib in self.includes[name]:
            files[lib] = self.libs[lib]
        return files

    def case_files(self, case: str) -> tuple[dict[str, bytes], str, str]:
        toml, csv, data = self.cases[case]
        files = self.netlist_files(CASE_NETLIST)
        tname = case.split("/")[-1] + ".toml"
        files[tname] = toml
        files[csv] = data
        return files, tname, csv


# ---------------------------------------------------------------------------- text helpers
def _lines(text: str) -> list[str]:
    return text.split("\n")


def _pick_line(rng: random.Random, lines: list[str], element_only=False, skip_title=True):
    idx = []
    for i, l in enumerate(lines):
        if skip_title and i == 0:
            continue
        s = l.strip()
        if not s or s.startswith("*"):
            continue
        if element_only and (s[0] in ".+" or not s[0].isalpha()):
            continue
        idx.append(i)
    return rng.choice(idx) if idx else None


def _tokens(line: str) -> list[re.Match]:
    return list(TOKEN_RE.finditer(line))


def _splice(line: str, m: re.Match, new: str) -> str:
    return line[:m.start()] + new + line[m.end():]


def _odd_number(rng: random.Random) -> str:
    return rng.choice(ODD_NUMBERS)


# ---------------------------------------------------------------------------- netlist ops
def token_op(rng: random.Random, text: str) -> tuple[str, str]:
    """One token-level mutation of a netlist text; returns (text, description)."""
    lines = _lines(text)
    kind = rng.choice(("delete", "duplicate", "swap", "number", "number", "number", "huge",
                       "node", "tie", "letter", "bracket", "quote", "param"))
    i = _pick_line(rng, lines, element_only=kind in ("node", "tie", "letter"))
    if i is None:
        i = _pick_line(rng, lines)
    if i is None:
        return text + "\n" + _odd_number(rng), "append a number"
    line = lines[i]
    toks = _tokens(line)
    if not toks:
        return text, "no-op"
    desc = f"line {i + 1}: "
    if kind == "delete":
        m = rng.choice(toks)
        lines[i] = _splice(line, m, "")
        desc += f"delete token {m.group()[:40]!r}"
    elif kind == "duplicate":
        m = rng.choice(toks)
        lines[i] = _splice(line, m, m.group() + " " + m.group())
        desc += f"duplicate token {m.group()[:40]!r}"
    elif kind == "swap" and len(toks) >= 2:
        a, b = sorted(rng.sample(range(len(toks)), 2))
        ta, tb = toks[a], toks[b]
        lines[i] = (line[:ta.start()] + tb.group() + line[ta.end():tb.start()] + ta.group()
                    + line[tb.end():])
        desc += f"swap tokens {ta.group()[:30]!r} and {tb.group()[:30]!r}"
    elif kind in ("number", "swap"):
        nums = [(m, n) for m in toks for n in NUM_RE.finditer(m.group())]
        if not nums:
            m = rng.choice(toks)
            new = _odd_number(rng)
            lines[i] = _splice(line, m, new)
            desc += f"token {m.group()[:30]!r} -> {new!r}"
        else:
            m, n = rng.choice(nums)
            new = _odd_number(rng)
            tok = m.group()
            newtok = tok[:n.start()] + new + tok[n.end():]
            lines[i] = _splice(line, m, newtok)
            desc += f"number {n.group()!r} in {tok[:30]!r} -> {new!r}"
    elif kind == "huge":
        m = rng.choice(toks)
        n = rng.choice(HUGE)
        new = rng.choice(("x" * n, "9" * n, m.group()[:1] + "a" * n, "{" + "(" * 200 + "1"
                          + ")" * 200 + "}"))
        lines[i] = _splice(line, m, new)
        desc += f"token {m.group()[:30]!r} -> a {len(new)}-char token"
    elif kind in ("node", "tie"):
        if len(toks) < 3:
            return text, "no-op"
        j = rng.choice((1, 2)) if len(toks) > 3 else 1
        if kind == "node":
            new = rng.choice(ODD_NODES)
            desc += f"node {toks[j].group()!r} -> {new!r}"
        else:
            new = toks[3 - j].group() if len(toks) > 3 else toks[0].group()
            desc += f"node {toks[j].group()!r} -> {new!r} (tied)"
        lines[i] = _splice(line, toks[j], new)
    elif kind == "letter":
        m = toks[0]
        new = rng.choice("RLCVIDEFGHBXKQJMSTWZOPUA")
        lines[i] = _splice(line, m, new + m.group()[1:])
        desc += f"element {m.group()!r} -> {new + m.group()[1:]!r}"
    elif kind == "bracket":
        spots = [k for k, c in enumerate(line) if c in "(){}"]
        if spots and rng.random() < 0.6:
            k = rng.choice(spots)
            lines[i] = line[:k] + line[k + 1:]
            desc += f"delete {line[k]!r} at col {k + 1}"
        else:
            k = rng.randrange(len(line) + 1)
            c = rng.choice("(){}")
            lines[i] = line[:k] + c + line[k:]
            desc += f"insert {c!r} at col {k + 1}"
    elif kind == "quote":
        k = rng.randrange(len(line) + 1)
        c = rng.choice("'\"")
        lines[i] = line[:k] + c + line[k:]
        desc += f"insert {c!r} at col {k + 1}"
    elif kind == "param":
        m = rng.choice(toks)
        new = rng.choice(("{nope}", "{rval*}", "{1/0}", "{sqrt(-1)}", "{", "}", "{}",
                          "{log(0)}", "{pi}", "{rval}", "{1e308*1e308}", "{a b}"))
        if "=" in m.group() and rng.random() < 0.7:
            k, _, _ = m.group().partition("=")
            new = k + "=" + new
        lines[i] = _splice(line, m, new)
        desc += f"token {m.group()[:30]!r} -> {new!r}"
    return "\n".join(lines), desc


def line_op(rng: random.Random, text: str) -> tuple[str, str]:
    lines = _lines(text)
    n = len(lines)
    kind = rng.choice(("delete", "delete", "duplicate", "move", "swap", "truncate", "join",
                       "comment", "ends", "card", "card", "card"))
    i = _pick_line(rng, lines) if n > 1 else None
    if kind == "ends":
        idx = [k for k, l in enumerate(lines) if l.strip().lower().startswith((".ends",
                                                                                ".end"))]
        if idx:
            k = rng.choice(idx)
            d = lines.pop(k)
            return "\n".join(lines), f"line {k + 1}: drop {d.strip()!r}"
        kind = "card"
    if kind == "card" or i is None:
        card = rng.choice(ODD_CARDS)
        word = card.split()[0].lower()
        same = [k for k, l in enumerate(lines) if k and l.split()[:1]
                and l.split()[0].lower() == word and word in (".tran", ".options", ".op",
                                                              ".dc", ".param", ".model")]
        if same and rng.random() < 0.6:
            k = rng.choice(same)
            lines[k] = card
            return "\n".join(lines), f"line {k + 1} -> {card!r}"
        k = rng.randrange(1, n + 1) if n > 1 else n
        lines.insert(k, card)
        return "\n".join(lines), f"insert {card!r} as line {k + 1}"
    if kind == "delete":
        d = lines.pop(i)
        return "\n".join(lines), f"line {i + 1}: delete {d.strip()[:50]!r}"
    if kind == "duplicate":
        lines.insert(i, lines[i])
        return "\n".join(lines), f"line {i + 1}: duplicate"
    if kind == "move":
        line = lines.pop(i)
        k = rng.randrange(0, n)
        lines.insert(k, line)
        return "\n".join(lines), f"move line {i + 1} to {k + 1}"
    if kind == "swap":
        k = rng.randrange(0, n)
        lines[i], lines[k] = lines[k], lines[i]
        return "\n".join(lines), f"swap lines {i + 1} and {k + 1}"
    if kind == "truncate":
        c = rng.randrange(0, max(1, len(lines[i])))
        lines[i] = lines[i][:c]
        return "\n".join(lines), f"line {i + 1}: truncate at col {c + 1}"
    if kind == "join" and i + 1 < n:
        lines[i:i + 2] = [lines[i] + " " + lines[i + 1]]
        return "\n".join(lines), f"join lines {i + 1} and {i + 2}"
    lines[i] = "* " + lines[i]
    return "\n".join(lines), f"line {i + 1}: comment out"


FILE_OPS = ("empty", "comments", "title", "bom", "crlf", "cr", "latin1", "badbytes", "nul",
            "tabs", "repeat", "upper", "noeol", "utf16", "blanks")


def file_op(rng: random.Random, data: bytes, kind: str | None = None) -> tuple[bytes, str]:
    kind = kind or rng.choice(FILE_OPS)
    if kind == "empty":
        return b"", "empty file"
    if kind == "comments":
        return b"* only a comment\n* and another\n", "comments only"
    if kind == "title":
        return data.split(b"\n", 1)[0] + b"\n", "title line only"
    if kind == "blanks":
        return b"title\n\n   \n\t\n", "title and blank lines"
    if kind == "bom":
        return b"\xef\xbb\xbf" + data, "UTF-8 BOM"
    if kind == "crlf":
        return data.replace(b"\n", b"\r\n"), "CRLF line ends"
    if kind == "cr":
        return data.replace(b"\n", b"\r"), "CR line ends"
    if kind == "noeol":
        return data.rstrip(b"\n"), "no final newline"
    if kind == "tabs":
        return data.replace(b" ", b"\t"), "tabs for spaces"
    if kind == "upper":
        return data.upper(), "upper case"
    if kind == "repeat":
        head, _, body = data.partition(b"\n")
        return head + b"\n" + body * 3, "body repeated 3 times"
    if kind == "utf16":
        return data.decode("utf-8", "replace").encode("utf-16"), "UTF-16"
    k = rng.randrange(len(data) + 1) if data else 0
    ins = {"latin1": b"\xe9\xb5", "badbytes": b"\xff\xfe\x80", "nul": b"\x00"}[kind]
    return data[:k] + ins + data[k:], f"{kind} bytes {ins!r} at offset {k}"


def _n_ops(rng: random.Random) -> int:
    r = rng.random()
    return 1 if r < 0.6 else 2 if r < 0.85 else 3


def mutate_netlist_text(rng: random.Random, data: bytes, family: str) -> tuple[bytes, list[str]]:
    ops = []
    if family == "file":
        new, d = file_op(rng, data)
        return new, [d]
    text = data.decode("utf-8")
    for _ in range(_n_ops(rng)):
        if family == "token" or (family == "lib" and rng.random() < 0.6):
            text, d = token_op(rng, text)
        else:
            text, d = line_op(rng, text)
        ops.append(d)
    out = text.encode("utf-8")
    if family == "lib" and rng.random() < 0.15:
        out, d = file_op(rng, out, rng.choice(("bom", "crlf", "empty", "latin1", "repeat")))
        ops.append(d)
    return out, ops


# ---------------------------------------------------------------------------- case ops
TOML_VALUES = ("0", "-1", "1e308", "nan", "inf", "-inf", "1e-30", "true", '"abc"', '""',
               '"nan"', "[1, 2]", "{a = 1}", "2000", "0.5", "1", "-0.02", "1e9", "3",
               '"F(Xnope)"', '"bogus"', '"none"', '"spline"', '"savgol"', '"x"', '"F"', '"t"',
               '"va"', '"w"', '"missing.csv"', '"."', '"v(nonode)"', '"F(Xx)|"', '"|"',
               '"force"', '"voltage"', '"other"', '"pos(nut)"', '"w(Xh.ge)"', '"F(Xx)"')
TOML_EXTRA = ("[offset]\nestimate = true", "[offset]\nvalue = 1e9", "[offset]\nvalue = 0.01",
              "[offset]\nestimate = true\nvalue = 0.1", "[params]\nnope = 1", "nope = 1",
              "[window]\nfrom = 5\nto = 1", "[compare.x]\nprobe = \"pos(nut)\"\nrole = \"force\"",
              "[compare.F2]\nprobe = \"F(Xx)\"\nrole = \"force\"",
              "[drive.Xnope]\ncolumn = \"x\"", "[drive.Xx]\ncolumn = \"F\"",
              "[compare.t]\nprobe = \"F(Xx)\"\nrole = \"force\"",
              "[drive.Xh]\ncolumn = \"x\"\nderivative = \"none\"",
              "[compare.va]\nprobe = \"va(Xh.Xgen)\"\nrole = \"voltage\"",
              "[window]\nfrom = -1e308\nto = 1e308", "[params]\nre = 0", "[params]\niac = -1",
              "name = 3", "data = \"case1.toml\"", "[[drive]]", "x = [", "= 1", "[compare]")


def toml_op(rng: random.Random, text: str) -> tuple[str, str]:
    lines = _lines(text)
    body = [i for i, l in enumerate(lines) if l.strip() and not l.lstrip().startswith("#")]
    keys = [i for i in body if "=" in lines[i] and not lines[i].lstrip().startswith("[")]
    heads = [i for i in body if lines[i].lstrip().startswith("[")]
    kind = rng.choice(("delkey", "delkey", "delhead", "rename", "value", "value", "value",
                       "head", "dup", "syntax", "extra", "extra", "file"))
    if kind == "delkey" and keys:
        i = rng.choice(keys)
        d = lines.pop(i)
        return "\n".join(lines), f"delete {d.strip()!r}"
    if kind == "delhead" and heads:
        i = rng.choice(heads)
        d = lines.pop(i)
        return "\n".join(lines), f"delete {d.strip()!r}"
    if kind == "rename" and keys:
        i = rng.choice(keys)
        k, _, v = lines[i].partition("=")
        new = rng.choice((k.strip() + "x", k.strip().upper(), k.strip()[:-1] or "q", "probes",
                          "colum", "derivate", "form", "too"))
        lines[i] = f"{new} ={v}"
        return "\n".join(lines), f"key {k.strip()!r} -> {new!r}"
    if kind == "value" and keys:
        i = rng.choice(keys)
        k, _, v = lines[i].partition("=")
        new = rng.choice(TOML_VALUES)
        lines[i] = f"{k.rstrip()} = {new}"
        return "\n".join(lines), f"{k.strip()} = {v.strip()[:30]} -> {new}"
    if kind == "head" and heads:
        i = rng.choice(heads)
        new = rng.choice(("[drive.Xnope]", "[drive.R1]", "[drive.Xh]", "[compare.nope]",
                          "[compare.t]", "[windows]", "[param]", "[drive]", "[compare.F.x]",
                          "[drive.Xx]", "[compare.F]", "[window]", "[offset]", "[params]"))
        old = lines[i].strip()
        lines[i] = new
        return "\n".join(lines), f"table {old} -> {new}"
    if kind == "dup" and heads:
        i = rng.choice(heads)
        j = i + 1
        while j < len(lines) and not lines[j].lstrip().startswith("["):
            j += 1
        lines[j:j] = lines[i:j]
        return "\n".join(lines), f"duplicate table {lines[i].strip()}"
    if kind == "syntax" and body:
        i = rng.choice(body)
        l = lines[i]
        spots = [k for k, c in enumerate(l) if c in '[]"=']
        if spots:
            k = rng.choice(spots)
            lines[i] = l[:k] + l[k + 1:]
            return "\n".join(lines), f"line {i + 1}: delete {l[k]!r}"
        lines[i] = l + ' "'
        return "\n".join(lines), f"line {i + 1}: unclosed quote"
    if kind == "file":
        new, d = file_op(rng, text.encode(), rng.choice(("empty", "bom", "crlf", "latin1",
                                                         "nul")))
        return new.decode("latin-1"), d
    extra = rng.choice(TOML_EXTRA)
    k = rng.choice(heads) if heads and rng.random() < 0.3 else len(lines)
    lines[k:k] = extra.split("\n")
    return "\n".join(lines), f"insert {extra!r} at line {k + 1}"


def csv_op(rng: random.Random, text: str) -> tuple[str, str]:
    lines = text.rstrip("\n").split("\n")
    head, rows = lines[0], lines[1:]
    ncol = head.count(",") + 1
    kind = rng.choice(("zero", "zero", "const", "nan", "nan", "unsorted", "repeat", "gap",
                       "coarse", "coarse", "few", "header", "unit", "ragged", "truncate",
                       "word", "huge", "sep", "shift", "scale", "file", "dropcol"))

    def col_op(fn):
        out = []
        for r in rows:
            c = r.split(",")
            if len(c) > j:
                c[j] = fn(c[j])
            out.append(",".join(c))
        return out

    j = rng.randrange(1, ncol) if ncol > 1 else 0
    cname = head.split(",")[j] if j < ncol else "?"
    desc = ""
    if kind == "zero":
        rows = col_op(lambda v: "0")
        desc = f"column {cname!r} all zero"
    elif kind == "const":
        c = rng.choice(("1", "-5", "0.000", "1e-300"))
        rows = col_op(lambda v: c)
        desc = f"column {cname!r} constant {c}"
    elif kind == "nan":
        cell = rng.choice(("nan", "", "NaN", "inf", "-inf", " "))
        n = rng.choice((1, 3, 50))
        for _ in range(n):
            r = rng.randrange(len(rows)) if rows else 0
            if rows:
                c = rows[r].split(",")
                c[j % len(c)] = cell
                rows[r] = ",".join(c)
        desc = f"{n} cell(s) of {cname!r} -> {cell!r}"
    elif kind == "unsorted" and len(rows) > 2:
        if rng.random() < 0.3:
            rows = rows[::-1]
            desc = "rows reversed"
        else:
            a, b = rng.sample(range(len(rows)), 2)
            rows[a], rows[b] = rows[b], rows[a]
            desc = f"rows {a + 2} and {b + 2} swapped"
    elif kind == "repeat" and rows:
        a = rng.randrange(len(rows))
        rows.insert(a, rows[a])
        desc = f"row {a + 2} repeated"
    elif kind == "gap" and len(rows) > 20:
        n = rng.choice((2, 10, 200, 1000))
        a = rng.randrange(1, max(2, len(rows) - n))
        del rows[a:a + n]
        desc = f"{n} rows deleted from row {a + 2}"
    elif kind == "coarse":
        n = rng.choice((2, 5, 20, 50, 200, 1000))
        rows = rows[::n]
        desc = f"every {n}th row kept"
    elif kind == "few":
        n = rng.choice((0, 1, 2, 3))
        rows = rows[:n]
        desc = f"{n} data row(s)"
    elif kind == "header":
        cols = head.split(",")
        new = rng.choice(("x", "F", "t [s]", "", "F [N]", "va", "x [m],y [m]", "T(Xx) [N]"))
        cols[j] = new
        head = ",".join(cols)
        desc = f"header {cname!r} -> {new!r}"
    elif kind == "unit":
        cols = head.split(",")
        k = rng.randrange(ncol)
        name = cols[k].split("[")[0].strip()
        new = rng.choice(("[kg]", "[mm]", "[ms]", "[]", "[N", "", "[1/0]", "[m/s]", "[V]",
                          "[rad]", "[furlong]", "[s]"))
        cols[k] = f"{name} {new}".strip()
        head = ",".join(cols)
        desc = f"unit of {name!r} -> {new!r}"
    elif kind == "ragged" and rows:
        a = rng.randrange(len(rows))
        c = rows[a].split(",")
        if rng.random() < 0.5 and len(c) > 1:
            c.pop()
            desc = f"row {a + 2} one cell short"
        else:
            c.append("1")
            desc = f"row {a + 2} one cell too many"
        rows[a] = ",".join(c)
    elif kind == "truncate":
        body = "\n".join([head] + rows)
        k = rng.randrange(len(body) // 2, len(body)) if body else 0
        return body[:k], f"file truncated at byte {k}"
    elif kind == "word" and rows:
        a = rng.randrange(len(rows))
        c = rows[a].split(",")
        new = rng.choice(("abc", "1,5", "1e400", "0x1", "1k", "--1", "\uff11", "1 2"))
        c[j % len(c)] = new
        rows[a] = ",".join(c)
        desc = f"row {a + 2} {cname!r} -> {new!r}"
    elif kind == "huge":
        v = rng.choice(("1e160", "1e308", "-1e308", "1e-300"))
        rows = col_op(lambda x: v if rng.random() < 0.5 else x)
        desc = f"half of {cname!r} -> {v}"
    elif kind == "sep":
        head = head.replace(",", ";")
        rows = [r.replace(",", ";") for r in rows]
        desc = "';' separator"
    elif kind == "shift":
        off = rng.choice((1e9, -5.0, 1e-9, 100.0))
        j = 0
        rows = col_op(lambda v: repr(float(v) + off) if _isfloat(v) else v)
        desc = f"time shifted by {off}"
    elif kind == "scale":
        f = rng.choice((1e-6, 1e3, 1e-3, -1.0))
        j = 0
        rows = col_op(lambda v: repr(float(v) * f) if _isfloat(v) else v)
        desc = f"time scaled by {f}"
    elif kind == "dropcol":
        def drop(r):
            c = r.split(",")
            if len(c) > j:
                del c[j]
            return ",".join(c)
        head = drop(head)
        rows = [drop(r) for r in rows]
        desc = f"column {cname!r} removed"
    elif kind == "file":
        new, d = file_op(rng, ("\n".join([head] + rows) + "\n").encode(),
                         rng.choice(("empty", "bom", "crlf", "latin1", "nul", "cr")))
        return new.decode("latin-1"), d
    else:
        rows = rows[:1]
        desc = "one data row"
    return "\n".join([head] + rows) + "\n", desc


def _isfloat(v: str) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False


# ---------------------------------------------------------------------------- commands
def netlist_argv(rng: random.Random, target: str, runnable: bool) -> list[str]:
    """A command using netlist ``target`` (written in the mutant's directory)."""
    if runnable:
        cmd = rng.choices(("run", "check", "equations", "analog", "export-spice", "reduce",
                           "sweep"), (60, 14, 6, 5, 5, 6, 4))[0]
    else:
        cmd = rng.choices(("check", "reduce", "analog", "export-spice", "equations"),
                          (64, 12, 8, 8, 8))[0]
    if cmd == "run":
        argv = ["run", target, "-o", "out.csv"]
        r = rng.random()
        if r < 0.1:
            argv.append("--energy")
        elif r < 0.2:
            argv.append("-q")
        elif r < 0.25:
            argv += ["--plot", "p.png"]
        return argv
    if cmd == "reduce":
        return ["reduce", target, "-o", "red.cir"] + (["--explain"] if rng.random() < 0.5
                                                      else [])
    if cmd == "export-spice":
        return ["export-spice", target, "-o", "spice.cir"]
    if cmd == "sweep" and target in ("rc_step.cir", "rlc_series.cir"):
        return ["sweep", target, "--param", "R1.r=1k,2k", "--jobs", "1", "-o", "sw.csv", "-q"]
    if cmd == "sweep":
        return ["run", target, "-o", "out.csv"]
    return [cmd, target]


def case_argv(rng: random.Random, tname: str, profile: str) -> list[str]:
    r = rng.random()
    if profile == "full" and r < 0.12:
        return ["fit", CASE_NETLIST, "--case", tname, "--free", "rac=0:300", "--pop", "5",
                "--iters", "1", "-o", "fit.json", "-q"]
    return ["compare", CASE_NETLIST, "--case", tname]


# base commands of argv mutants: (argv, files needed: 'netlist:NAME' or 'case:NAME')
def _argv_bases(corpus: Corpus, profile: str):
    small = QUICK_RUN_TARGETS if profile == "quick" else tuple(corpus.run_targets)
    bases = []
    for t in small:
        bases.append((["run", t, "-o", "out.csv"], t, None, 5))
    bases += [
        (["run", "rc_step.cir", "-o", "out.csv", "--set", "rval=2k"], "rc_step.cir", None, 6),
        (["run", "rc_step.cir", "-o", "out.csv", "--plot", "p.png"], "rc_step.cir", None, 4),
        (["run", "rc_step.cir", "-o", "out.csv", "--periodic", "1m"], "rc_step.cir", None, 4),
        (["check", "rc_step.cir"], "rc_step.cir", None, 3),
        (["sweep", "rc_step.cir", "--param", "rval=1k,2k", "--jobs", "1", "-o", "sw.csv", "-q"],
         "rc_step.cir", None, 6),
        (["reduce", "gear_train.cir", "-o", "red.cir", "--json", "red.json"], "gear_train.cir",
         None, 3),
        (["equations", "rc_step.cir"], "rc_step.cir", None, 1),
        (["export-spice", "rc_step.cir", "-o", "spice.cir"], "rc_step.cir", None, 1),
        (["analog", "mass_spring_damper.cir"], "mass_spring_damper.cir", None, 1),
        (["compare", CASE_NETLIST, "--case", "CASE"], CASE_NETLIST, "case", 6),
    ]
    if profile == "full":
        bases.append((["fit", CASE_NETLIST, "--case", "CASE", "--free", "rac=0:300", "--pop",
                       "5", "--iters", "1", "-o", "fit.json", "-q"], CASE_NETLIST, "case", 4))
    return bases


OUT_BAD = ("nodir/out.csv", ".", "outdir", "", "out.csv/", "out", "nodir/deeper/x.csv",
           "out.txt")
PLOT_BAD = ("p.xyz", "p", "p.PNG", "p.pdf", "p.svg", "nodir/p.png", ".", "outdir", "p.png.",
            "", "p.jpg")
SET_BAD = ("x", "=", "rval=", "rval=abc", "rval=nan", "rval=inf", "rval=1e308", "rval=-1",
           "nope=1", "R1.nope=2", "R1.r=0", "C1.c=-1", "R1.r=nan", "rval=\uff11k", "rval=1+1",
           "rval=--1", "rval=0", "C1.c=1e-30", "R1.r=1e-300", "Xnope.r=1", "=1", "rval=1e-30",
           "R1.r=inf", ".r=1", "R1.=1", "rval=1kg", "RVAL=1k", "rval=1k=2")
PERIODIC_BAD = ("0", "-1", "abc", "nan", "inf", "1e-30", "1e308", "auto", "", "1e-3", "-inf",
                "1m", "5m", "1e-12")
JOBS_BAD = ("0", "-1", "abc", "1.5", "", "1e3", "2")
POP_BAD = ("0", "4", "-1", "abc", "1e3", "5.5", "")
PARAM_BAD = ("rval", "rval=", "rval=1:0:1", "rval=1:2:0", "rval=1:2:-1", "rval=a,b",
             "nope=1,2", "R1.r=1,2", "R1.nope=1,2", "rval=nan,1", "rval=inf", "=1,2",
             "rval=1,,2", "rval=1k:2k:0.5k", "rval=0,1k", "rval=-1k,1k", "C1.c=0,1u",
             "rval=1:2:1:3", "rval=1e308,1e308", "rval=1k;2k")
FREE_BAD = ("rac", "rac=1", "rac=5:1", "nope=0:1", "rac=0:inf", "rac=nan:1", "rac=1:1",
            "Xh.rac=0:1", "rac=-inf:0", "rac=0:1e308", "re=0:100", "rac=a:b", "rac=:")
WEIGHTS_BAD = ("force=-1", "force=abc", "bogus=1", "force=nan", "force=0,voltage=0", "force",
               "force=1,", "", "force=inf", "voltage=1e308")
CASE_BAD = ("missing.toml", ".", CASE_NETLIST, "CSV", "", "outdir", "CASE CASE")
FILE_BAD = ("missing.cir", ".", "", "outdir", "blob.bin", "CSV", "harvester_simplified.lib",
            "nodir/x.cir")


def argv_mutant(rng: random.Random, corpus: Corpus, profile: str):
    bases = _argv_bases(corpus, profile)
    argv, target, need, _ = rng.choices(bases, [b[3] for b in bases])[0]
    argv = list(argv)
    cases = QUICK_CASES if profile == "quick" else tuple(sorted(corpus.cases))
    if need == "case":
        files, tname, csvname = corpus.case_files(rng.choice(cases))
        argv = [tname if a == "CASE" else a for a in argv]
    else:
        files = corpus.netlist_files(target)
        tname, csvname = None, None
    files["outdir/"] = b""
    files["blob.bin"] = bytes(rng.randrange(256) for _ in range(512))
    cmd = argv[0]
    ops, blame = [], []

    def put(opt, value, replace=True):
        """Set option ``opt`` to ``value`` (replacing its first occurrence)."""
        if replace and opt in argv[:-1]:
            argv[argv.index(opt) + 1] = value
        else:
            argv.extend([opt, value])
        ops.append(f"{opt} {value!r}")
        blame.extend([opt, value] + value.split("=", 1) if value else [opt])

    choices = ["unknown", "missingvalue", "file", "dup", "command"]
    if cmd in ("run", "export-spice", "reduce", "sweep", "fit"):
        choices += ["output"] * 3
    if cmd in ("run", "reduce"):
        choices += ["set"] * 3
    if cmd == "run":
        choices += ["plot"] * 2 + ["periodic"] * 3
    if cmd == "sweep":
        choices += ["param"] * 4 + ["jobs"] * 2
    if cmd in ("compare", "fit"):
        choices += ["weights", "metric", "case", "case", "cset"]
    if cmd == "fit":
        choices += ["free", "free", "pop", "iters", "seed", "jobs"]
    if cmd == "reduce":
        choices += ["share", "keep", "json"]
    for _ in range(1 if rng.random() < 0.75 else 2):
        kind = rng.choice(choices)
        if kind == "unknown":
            opt = rng.choice(("--bogus", "--bogus=1", "-Z", "--sett", "--o", "-", "--"))
            argv.insert(rng.randrange(1, len(argv) + 1), opt)
            ops.append(f"insert {opt!r}")
            blame.append(opt)
        elif kind == "missingvalue":
            opt = {"run": "--set", "sweep": "--param", "compare": "--case", "fit": "--free",
                   "reduce": "--keep"}.get(cmd, "-o")
            argv.append(opt)
            ops.append(f"{opt} without a value")
            blame.append(opt)
        elif kind == "file":
            new = rng.choice(FILE_BAD)
            new = csvname if new == "CSV" and csvname else "out.csv" if new == "CSV" else new
            argv[1] = new
            ops.append(f"input file -> {new!r}")
            blame.extend([new] if new else ["file"])
        elif kind == "dup" and len(argv) > 2:
            k = rng.randrange(2, len(argv))
            argv.insert(k, argv[k])
            ops.append(f"duplicate {argv[k]!r}")
            blame.append(argv[k])
        elif kind == "command":
            new = rng.choice(("rnu", "", "RUN", "runs", "derive", "help"))
            argv[0] = new
            ops.append(f"command -> {new!r}")
            blame.append(new or "command")
        elif kind == "output":
            put("-o", rng.choice(OUT_BAD))
        elif kind == "plot":
            put("--plot", rng.choice(PLOT_BAD))
        elif kind == "set":
            put("--set", rng.choice(SET_BAD), replace=rng.random() < 0.5)
        elif kind == "periodic":
            opt = rng.choice(("--periodic", "--periodic", "--periodic-tol", "--periodic-max",
                              "--periodic-keep"))
            val = rng.choice(PERIODIC_BAD if opt == "--periodic" else
                             ("0", "-1", "nan", "abc", "1e308", "1", "100", "1e-30", ""))
            if opt != "--periodic" and "--periodic" not in argv:
                argv += ["--periodic", "1m"]
            put(opt, val)
        elif kind == "param":
            put("--param", rng.choice(PARAM_BAD), replace=rng.random() < 0.7)
        elif kind == "jobs":
            put("--jobs", rng.choice(JOBS_BAD))
        elif kind == "weights":
            put("--weights", rng.choice(WEIGHTS_BAD))
        elif kind == "metric":
            put("--metric", rng.choice(("bogus", "EQ8", "", "nrmse", "rms")))
        elif kind == "case":
            new = rng.choice(CASE_BAD)
            new = csvname if new == "CSV" else new
            if new == "CASE CASE":
                argv.insert(argv.index("--case") + 1, tname)
                ops.append("the case twice")
                blame.append(tname)
            else:
                put("--case", new)
        elif kind == "cset":
            put("--set", rng.choice(("re=abc", "nope=1", "re=0", "re=-1", "re=nan",
                                     "iac=1e308", "rac=0", "x", "re=", "lead=1")))
        elif kind == "free":
            put("--free", rng.choice(FREE_BAD), replace=rng.random() < 0.6)
        elif kind == "pop":
            put("--pop", rng.choice(POP_BAD))
        elif kind == "iters":
            put("--iters", rng.choice(("0", "-1", "abc", "")))
        elif kind == "seed":
            put("--seed", rng.choice(("abc", "-1", "1e3", "99999999999999999999", "")))
        elif kind == "share":
            put("--inertia-share", rng.choice(("1", "-0.1", "abc", "nan", "0", "inf")))
        elif kind == "keep":
            put("--keep", rng.choice(("Xnope", "Xg", "", "*")))
        elif kind == "json":
            put("--json", rng.choice(("nodir/x.json", ".", "outdir", "")))
    return argv, files, target, ops, blame


# ---------------------------------------------------------------------------- entry point
def make_mutant(corpus: Corpus, seed: int, index: int, profile: str = "full") -> Mutant:
    """Mutant ``index`` of ``seed`` (deterministic for a given corpus and profile)."""
    rng = random.Random(f"{seed}:{index}:{profile}")
    fam = FAMILIES[profile]
    family = rng.choices(list(fam), list(fam.values()))[0]
    run_targets = QUICK_RUN_TARGETS if profile == "quick" else tuple(corpus.run_targets)
    if family in ("token", "line", "file"):
        runnable = rng.random() < (0.75 if profile == "quick" else 0.6)
        pool = run_targets if runnable else corpus.other_targets
        target = rng.choice(sorted(pool))
        files = corpus.netlist_files(target)
        files[target], ops = mutate_netlist_text(rng, files[target], family)
        argv = netlist_argv(rng, target, runnable)
        return Mutant(seed, index, profile, family, target, ops, argv, files)
    if family == "lib":
        lib = rng.choice(sorted(l for l, users in corpus.lib_users.items() if users))
        user = rng.choice(sorted(corpus.lib_users[lib]))
        files = corpus.netlist_files(user)
        files[lib], ops = mutate_netlist_text(rng, files[lib], "lib")
        argv = ["check", user] if rng.random() < 0.85 else ["reduce", user, "-o", "red.cir"]
        return Mutant(seed, index, profile, family, lib, ops, argv, files)
    if family in ("toml", "csv"):
        cases = QUICK_CASES if profile == "quick" else tuple(sorted(corpus.cases))
        files, tname, csvname = corpus.case_files(rng.choice(cases))
        ops = []
        name = tname if family == "toml" else csvname
        text = files[name].decode("utf-8")
        for _ in range(_n_ops(rng)):
            text, d = (toml_op if family == "toml" else csv_op)(rng, text)
            ops.append(d)
        files[name] = text.encode("latin-1") if _latin(text) else text.encode("utf-8")
        return Mutant(seed, index, profile, family, name, ops, case_argv(rng, tname, profile),
                      files)
    argv, files, target, ops, blame = argv_mutant(rng, corpus, profile)
    return Mutant(seed, index, profile, "argv", target, ops, argv, files, blame)


def _latin(text: str) -> bool:
    """Text that came from bytes decoded as latin-1 (a file-level op on a case file)."""
    return any("\x80" <= c <= "\xff" for c in text) and all(ord(c) < 256 for c in text)


def mutants(corpus: Corpus, seed: int, count: int, profile: str = "full", start: int = 0):
    for k in range(start, start + count):
        yield make_mutant(corpus, seed, k, profile)
