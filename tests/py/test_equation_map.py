"""The equation map (docs/equations.md) against the equation tags in the code.

A tag is a paper equation cited in a source file: "Eq. 25", "Eqs. 18-23", "Eqs. 3, 5, 7",
"Eq. B.9" (Appendix B). Each row of the map names one equation or a range and the files that
implement or test it, by layer (flight software, plant, Python reference, tests). The test fails
when they disagree:

- a file tags an equation and no row of that equation lists the file (a tag missing from the
  map);
- a row lists a file that does not tag any of the row's equations, or does not exist (a map
  entry with no code);
- a file sits in the wrong layer's column, or a row's specification section (docs/X.md §N) is
  not a heading of that document.

The parser is checked on a known snippet too, so an empty scan cannot pass silently.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

MAP = "docs/equations.md"
# source files that may carry tags (the product and its tests)
SOURCE = re.compile(r"\.(c|h|py)$")
# an equation number: 25 or B.9
_NUM = r"(?:B\.)?\d+"
_RANGE = rf"{_NUM}(?:\s?[-–]\s?{_NUM})?"
# "Eq. 25", "Eq. 16-17", "Eqs. 18-23", "Eqs. 18–20", "Eqs. 3, 5, 7, 13" (a list only after
# the plural, so "Eq. 33, 12 rows" is one tag)
TAG = re.compile(rf"\bEq\.\s?({_RANGE})|\bEqs\.\s?({_RANGE}(?:,\s?{_RANGE}(?![\d.]))*)")
# columns of the map after "equation | what | specification": layer name -> path prefixes
LAYERS = {
    "flight software": ("fsw/",),
    "plant": ("sim/", "config/"),
    "Python reference": ("harness/",),
    "tests": ("tests/",),
}


def expand(spec: str) -> set[str]:
    """The equation numbers of a tag's text: "18-20" -> {"18", "19", "20"}, "B.9-B.12" ->
    {"B.9", ..., "B.12"}, "3, 5" -> {"3", "5"}."""
    out: set[str] = set()
    for part in re.split(r",\s?", spec):
        m = re.fullmatch(rf"({_NUM})\s?[-–]\s?({_NUM})", part.strip())
        if not m:
            out.add(part.strip())
            continue
        a, b = m.group(1), m.group(2)
        pa, pb = a.startswith("B."), b.startswith("B.")
        if pa != pb:
            raise ValueError(f"mixed range {spec!r}")
        lo, hi = int(a.removeprefix("B.")), int(b.removeprefix("B."))
        if hi < lo:
            raise ValueError(f"empty range {spec!r}")
        out |= {("B." if pa else "") + str(k) for k in range(lo, hi + 1)}
    return out


def tags_in(text: str) -> set[str]:
    out: set[str] = set()
    for m in TAG.finditer(text):
        out |= expand(m.group(1) or m.group(2))
    return out


def scan(root: Path) -> dict[str, set[str]]:
    """file -> the equations it tags, over the repository's tracked source files."""
    files = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True,
                           check=True).stdout.split()
    out: dict[str, set[str]] = {}
    for f in files:
        if not SOURCE.search(f) or f == "tests/py/test_equation_map.py":
            continue
        t = tags_in((root / f).read_text(encoding="utf-8", errors="replace"))
        if t:
            out[f] = t
    return out


def parse_map(text: str) -> list[dict]:
    """Rows of the map's table: equations (set), spec, and per layer the listed files."""
    rows = []
    header: list[str] | None = None
    for line in text.splitlines():
        if not line.startswith("|"):
            header = None if not line.strip() else header
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == "equation":
            header = cells
            continue
        if header is None or set(cells[0]) <= {"-", ":"}:
            continue
        row = dict(zip(header, cells))
        eqs = tags_in(row["equation"])
        if not eqs:
            raise ValueError(f"{MAP}: row without an equation tag: {line}")
        files = {layer: set(re.findall(r"`([\w./-]+\.(?:c|h|py))`", row.get(layer, "")))
                 for layer in LAYERS}
        rows.append({"line": line, "eqs": eqs, "spec": row.get("specification", ""),
                     "files": files})
    return rows


@pytest.fixture(scope="module")
def code(repo_root: Path) -> dict[str, set[str]]:
    return scan(repo_root)


@pytest.fixture(scope="module")
def rows(repo_root: Path) -> list[dict]:
    r = parse_map((repo_root / MAP).read_text(encoding="utf-8"))
    assert r, f"{MAP}: no rows"
    return r


def test_parser_on_known_text() -> None:
    assert tags_in("the force (Eq. 25) and Eqs. 18-20, and Eq. B.9") == \
        {"25", "18", "19", "20", "B.9"}
    assert tags_in("Eqs. 3, 5, 7, 13 of the paper; Eqs. B.9–B.11") == \
        {"3", "5", "7", "13", "B.9", "B.10", "B.11"}
    assert tags_in("Eq. 33, 12 rows; Eq. 16-17") == {"33", "16", "17"}
    assert tags_in("docs/model.md §3 and 1.5 mN") == set()
    with pytest.raises(ValueError):
        expand("20-18")


def test_every_tag_is_in_the_map(code, rows) -> None:
    missing = []
    for f, eqs in sorted(code.items()):
        for e in sorted(eqs):
            if not any(e in r["eqs"] and any(f in fs for fs in r["files"].values())
                       for r in rows):
                missing.append(f"{f}: Eq. {e}")
    assert not missing, (f"tags in the code with no row of {MAP} listing the file "
                         f"({len(missing)}): " + "; ".join(missing))


def test_every_map_entry_has_code(code, rows, repo_root: Path) -> None:
    bad = []
    for r in rows:
        for layer, files in r["files"].items():
            for f in sorted(files):
                if not (repo_root / f).is_file():
                    bad.append(f"{f} (no such file) in: {r['line']}")
                elif not (code.get(f, set()) & r["eqs"]):
                    bad.append(f"{f} tags none of Eq. {sorted(r['eqs'])}")
                elif not f.startswith(LAYERS[layer]):
                    bad.append(f"{f} is not in the {layer} layer {LAYERS[layer]}")
    assert not bad, f"{MAP} entries without matching code: " + "; ".join(bad)


def test_every_row_has_a_specification_section(rows, repo_root: Path) -> None:
    bad = []
    for r in rows:
        refs = re.findall(r"(docs/[\w-]+\.md) §(\d+)", r["spec"])
        if not refs:
            bad.append(f"no docs/X.md §N in: {r['line']}")
        for doc, sec in refs:
            text = (repo_root / doc).read_text(encoding="utf-8")
            if not re.search(rf"^## §{sec}\.", text, re.M):
                bad.append(f"{doc} has no heading §{sec} (row {sorted(r['eqs'])})")
    assert not bad, "; ".join(bad)


def test_every_paper_equation_of_the_model_is_implemented(rows) -> None:
    """The equations of motion, the forces and the controller each have a flight-core or
    plant implementation, a Python reference and a test in the map."""
    need = {str(k) for k in (*range(18, 26), 26, 27, 28, 29, 30, 31, 32, 33)}
    for e in sorted(need, key=int):
        rs = [r for r in rows if e in r["eqs"]]
        assert rs, f"Eq. {e} has no row in {MAP}"
        impl = set().union(*(r["files"]["flight software"] | r["files"]["plant"] for r in rs))
        ref = set().union(*(r["files"]["Python reference"] for r in rs))
        tst = set().union(*(r["files"]["tests"] for r in rs))
        assert impl and ref and tst, (f"Eq. {e}: implementation {sorted(impl)}, reference "
                                      f"{sorted(ref)}, tests {sorted(tst)}: one is empty")
