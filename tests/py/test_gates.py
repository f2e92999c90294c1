"""Build gates: the one flight entry point and the module boundaries (docs/architecture.md).

- Entry-point gate: no product object outside fsw/core references the controller step
  (ctf_fsw_step, ctf_fsw_init, ctf_thetad_step): the LCM node, `ctf-fsw eval`, `ctf-batch`, the
  Cortex-M7 target image (and ctf-pil, which flies it) and the ground tool fly the flight
  software through ctf_app_update only; the target's objects reference no allocator.
  Checked on the compiled objects (`nm -u`), so a call through a macro or another name of the
  same symbol is caught too; the gate itself is shown to fail on a probe object that calls
  the step.
- Oracle gate: the dense theta-D reference (tests/oracle, libctforacle) calls no function of
  the product: no symbol defined by an object of fsw/ is undefined in the oracle's objects
  (it takes types and sizes from fsw/core's headers and the table's data only; its solves
  are LAPACKE's). Compiled here from the sources with the module's own flags, so it does not
  depend on which targets were built; shown to fail on a probe that calls ctf_sdc_F.
- Include gate: each module is compiled with the include paths of its own dependencies only
  (Makefile INC_*); a deliberate wrong-way include (a probe) fails to compile, a right-way one
  compiles.
"""

from __future__ import annotations

import shlex
import subprocess
from pathlib import Path

import pytest

# the controller step and its initialisation: only fsw/core's application may call them
FORBIDDEN = ("ctf_fsw_step", "ctf_fsw_init", "ctf_thetad_step")
# product objects outside fsw/core (tests, the oracle and benchmarks may call the step)
PRODUCT_DIRS = ("fsw/app", "fsw/pil", "fsw/link", "fsw/ground", "sim/app", "sim/run", "sim",
                "config", "batch", "faults", "lcm_types")
# the flight target's own objects in the Cortex-M7 build (mk/pil.mk: build/arm/)
TARGET_OBJS = ("ctf_target_main.o", "ctf_target_bsp.o", "ctf_target_startup.o",
               "ctf_target_table.o", "ctf_link.o")
ALLOCATOR = ("malloc", "calloc", "realloc", "free", "_sbrk", "_malloc_r", "_free_r",
             "_realloc_r", "_calloc_r", "_sbrk_r", "sbrk")


def _undefined(obj: Path) -> set[str]:
    r = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True)
    return {ln.split()[-1] for ln in r.stdout.splitlines() if ln.strip()}


def _offenders(objs: list[Path]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for o in objs:
        bad = sorted(_undefined(o) & set(FORBIDDEN))
        if bad:
            out[str(o)] = bad
    return out


def _product_objects(build_dir: Path) -> list[Path]:
    objs: list[Path] = []
    for d in PRODUCT_DIRS:
        objs += sorted((build_dir / "obj" / d).glob("*.o"))
    return objs


def test_no_product_code_calls_the_controller_step(build_dir: Path) -> None:
    objs = _product_objects(build_dir)
    names = {o.parent.relative_to(build_dir / "obj").as_posix() for o in objs}
    # the gate looks at every application that flies the flight software
    for need in ("fsw/app", "batch", "fsw/ground", "sim/app"):
        assert need in names, f"no objects of {need} in {build_dir}/obj: build first (make all)"
    assert any(o.name == "ctf_batch.o" for o in objs) and \
        any(o.name == "ctf_fsw_node.o" for o in objs)
    bad = _offenders(objs)
    assert not bad, f"product code calls the controller step directly: {bad}"
    # and they do fly it through the entry point
    uses = [o.name for o in objs if "ctf_app_update" in _undefined(o)]
    assert {"ctf_fsw_node.o", "ctf_fsw_main.o", "ctf_batch.o"} <= set(uses), uses
    print(f"[ figure ] entry-point gate: {len(objs)} product objects, none references "
          f"{', '.join(FORBIDDEN)}; ctf_app_update called from {', '.join(sorted(uses))}")


def test_target_image_flies_through_the_entry_point_without_a_heap(build_dir: Path) -> None:
    """The Cortex-M7 target (fsw/target, fsw/link; docs/pil.md): its objects call
    ctf_app_update, never the step, and reference no allocator (the linked image is checked
    for heap symbols by bench/arm/footprint.py in make fsw-arm too)."""
    objs = [build_dir / "arm" / n for n in TARGET_OBJS]
    missing = [str(o) for o in objs if not o.is_file()]
    assert not missing, f"target objects missing (make pil-deps): {missing}"
    assert _offenders(objs) == {}
    heap = {str(o): sorted(_undefined(o) & set(ALLOCATOR)) for o in objs}
    assert all(not v for v in heap.values()), heap
    assert "ctf_app_update" in _undefined(build_dir / "arm" / "ctf_target_main.o")
    print(f"[ figure ] target gate: {len(objs)} target objects, ctf_app_update only, no "
          f"allocator")


def test_entry_point_gate_catches_a_direct_call(tmp_path: Path, repo_root: Path) -> None:
    """The gate can fail: an object that calls ctf_fsw_step is reported."""
    src = tmp_path / "probe.c"
    src.write_text('#include "ctf_fsw.h"\n'
                   "int probe(ctf_fsw_t *w, const ctf_fsw_input_t *i, ctf_fsw_output_t *o);\n"
                   "int probe(ctf_fsw_t *w, const ctf_fsw_input_t *i, ctf_fsw_output_t *o)\n"
                   "{ return (int)ctf_fsw_step(w, i, o); }\n")
    obj = tmp_path / "probe.o"
    subprocess.run(["gcc", "-std=c99", f"-I{repo_root / 'fsw/core'}", "-c", str(src), "-o",
                    str(obj)], check=True)
    assert _offenders([obj]) == {str(obj): ["ctf_fsw_step"]}



def _defined(obj: Path) -> set[str]:
    r = subprocess.run(["nm", "--defined-only", "-g", str(obj)], capture_output=True,
                       text=True, check=True)
    return {ln.split()[-1] for ln in r.stdout.splitlines() if len(ln.split()) >= 3}


def _fsw_symbols(build_dir: Path) -> set[str]:
    objs = sorted((build_dir / "obj" / "fsw").rglob("*.o"))
    dirs = {o.parent.relative_to(build_dir / "obj").as_posix() for o in objs}
    assert {"fsw/core", "fsw/ground", "fsw/app"} <= dirs, \
        f"objects of fsw/ missing in {build_dir}/obj ({sorted(dirs)}): build first (make all)"
    syms: set[str] = set()
    for o in objs:
        syms |= _defined(o)
    assert {"ctf_sdc_F", "ctf_sdc_Bm", "ctf_lyap_solve", "ctf_sdc_check_state",
            "ctf_thetad_step"} <= syms
    return syms


def _oracle_objects(repo_root: Path, build_dir: Path, tmp_path: Path,
                    extra: dict[str, str] | None = None) -> list[Path]:
    flags = _module_flags(repo_root, build_dir, "tests/oracle")
    srcs = sorted((repo_root / "tests" / "oracle").glob("*.c"))
    assert srcs, "no sources in tests/oracle"
    for name, text in (extra or {}).items():
        (tmp_path / name).write_text(text)
        srcs.append(tmp_path / name)
    objs = []
    for src in srcs:
        obj = tmp_path / (src.stem + ".o")
        r = subprocess.run(["gcc", "-std=c99", "-O1", *flags, "-c", str(src), "-o", str(obj)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        objs.append(obj)
    return objs


def _oracle_offenders(objs: list[Path], product: set[str]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for o in objs:
        bad = sorted(_undefined(o) & product)
        if bad:
            out[o.name] = bad
    return out


def test_oracle_calls_no_product_function(repo_root: Path, build_dir: Path,
                                          tmp_path: Path) -> None:
    product = _fsw_symbols(build_dir)
    objs = _oracle_objects(repo_root, build_dir, tmp_path)
    bad = _oracle_offenders(objs, product)
    assert not bad, f"the dense theta-D oracle calls product code: {bad}"
    und: set[str] = set()
    for o in objs:
        und |= _undefined(o)
    # no project symbol at all, and its Lyapunov solves are LAPACKE's
    assert not {u for u in und if u.startswith("ctf_")}, und
    assert {"LAPACKE_dgees", "LAPACKE_dtrsyl"} <= und, und
    print(f"[ figure ] oracle gate: {len(objs)} oracle object(s), none of {len(product)} "
          f"symbols defined in fsw/ referenced; external: {', '.join(sorted(und))}")


def test_oracle_gate_catches_a_product_call(repo_root: Path, build_dir: Path,
                                            tmp_path: Path) -> None:
    """The gate can fail: an oracle source that calls the product's F(X) is reported."""
    probe = ('#include "ctf_sdc.h"\n'
             "int ctf_oracle_probe(const ctf_sdc_params_t *p, const double *X, ctf_mat_t *F);\n"
             "int ctf_oracle_probe(const ctf_sdc_params_t *p, const double *X, ctf_mat_t *F)\n"
             "{ return (int)ctf_sdc_F(p, X, F); }\n")
    objs = _oracle_objects(repo_root, build_dir, tmp_path, {"probe_oracle.c": probe})
    assert _oracle_offenders(objs, _fsw_symbols(build_dir)) == \
        {"probe_oracle.o": ["ctf_sdc_F"]}


def _module_flags(repo_root: Path, build_dir: Path, module: str) -> list[str]:
    r = subprocess.run(["make", "-s", "--no-print-directory", f"BUILD={build_dir}",
                        "print-module-inc", f"MODULE={module}"], cwd=repo_root,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    flags = shlex.split(r.stdout.strip())
    # relative -I paths are the repository's
    return [f"-I{repo_root / f[2:]}" if f.startswith("-I") and not f[2:].startswith("/")
            else f for f in flags]


# module -> (a header it may include, headers of modules it must not see)
BOUNDARIES = {
    "fsw/core": ("ctf_thetad.h", ["ctf_plant.h", "ctf_scenario.h", "ctf_ground.h",
                                  "ctf_lcmio.h", "ctf_state_t.h", "ctf_run.h"]),
    "sim": ("ctf_sim.h", ["ctf_scenario.h", "ctf_fsw.h", "ctf_run.h", "ctf_lcmio.h"]),
    "config": ("ctf_scenario.h", ["ctf_plant.h", "ctf_fsw.h", "ctf_ground.h"]),
    "sim/run": ("ctf_scenario.h", ["ctf_fsw.h", "ctf_ground.h", "ctf_lcmio.h"]),
    "fsw/ground": ("ctf_scenario.h", ["ctf_plant.h", "ctf_run.h", "ctf_lcmio.h"]),
    "fsw/app": ("ctf_sil_rules.h", ["ctf_plant.h", "ctf_scenario.h", "ctf_ground.h",
                                    "ctf_run.h"]),
    "sim/app": ("ctf_lcmio.h", ["ctf_fsw.h", "ctf_app.h", "ctf_ground.h"]),
    "batch": ("ctf_app.h", ["ctf_lcmio.h", "ctf_state_t.h"]),
    "fsw/link": ("ctf_app.h", ["ctf_lcmio.h", "ctf_state_t.h", "ctf_fsw_node.h",
                               "ctf_target.h", "ctf_plant.h"]),
    "fsw/target": ("ctf_link.h", ["ctf_lcmio.h", "ctf_fsw_node.h", "ctf_pil_target.h",
                                  "ctf_plant.h", "ctf_scenario.h"]),
    "fsw/pil": ("ctf_pil_target.h", ["ctf_target.h", "ctf_plant.h", "ctf_scenario.h",
                                     "ctf_ground.h", "ctf_run.h"]),
}


def _compiles(flags: list[str], header: str, tmp_path: Path) -> tuple[bool, str]:
    src = tmp_path / "probe.c"
    src.write_text(f'#include "{header}"\nint ctf_probe(void);\n'
                   'int ctf_probe(void) { return 0; }\n')
    r = subprocess.run(["gcc", "-std=c99", "-fsyntax-only", *flags, str(src)],
                       capture_output=True, text=True, timeout=60)
    return r.returncode == 0, r.stderr


@pytest.mark.parametrize("module", list(BOUNDARIES))
def test_wrong_way_include_fails_to_compile(module: str, repo_root: Path, build_dir: Path,
                                            tmp_path: Path) -> None:
    flags = _module_flags(repo_root, build_dir, module)
    ok_header, forbidden = BOUNDARIES[module]
    ok, err = _compiles(flags, ok_header, tmp_path)
    assert ok, f"{module}: the allowed include {ok_header} does not compile: {err}"
    for h in forbidden:
        ok, err = _compiles(flags, h, tmp_path)
        assert not ok, f"{module} can include {h} (flags {flags}): the boundary is not enforced"
        assert "No such file" in err, err
    print(f"[ figure ] include gate {module}: {ok_header} compiles; "
          f"{', '.join(forbidden)} do not")


def test_no_relative_include_escapes_a_module(repo_root: Path) -> None:
    """A quoted include with a path (../sim/ctf_plant.h) would bypass the include paths."""
    bad = []
    for d in ("fsw", "sim", "config", "batch", "faults", "lcm_types", "bench"):
        for f in sorted((repo_root / d).rglob("*.[ch]")):
            for n, line in enumerate(f.read_text().splitlines(), 1):
                s = line.strip()
                if s.startswith("#include \"") and "/" in s.split('"')[1]:
                    bad.append(f"{f.relative_to(repo_root)}:{n}: {s}")
    assert not bad, bad


def test_no_reference_outside_the_repository(repo_root: Path) -> None:
    """The product is self-contained: no tracked file refers to the specification folder that
    once lay beside the repository (a "shared" folder one level up, with a "spec" folder in it)
    or names its files (the upper-case MODEL, CONTROL, SIL and NAV notes, .md) as a path.
    The specification is docs/model.md, docs/control.md and docs/sil.md, cited as
    `docs/model.md §N`.

    Every file of `git ls-files` is read (binary files, those with a NUL byte, are skipped;
    a tracked symbolic link is checked by its target). The patterns are written so that this
    file does not match itself, and are shown to match on probes first, so the gate can fail.
    """
    import os
    import re

    patterns = [
        re.compile(r"\.\./shared"),                                  # the folder beside the repo
        re.compile(r"shared/spe[c]"),                                # ... wherever it is named
        re.compile(r"(?<![\w.-])(?:MODEL|CONTROL|SIL|NAV)\.md\b"),   # the spec files as paths
    ]

    def hits(text: str) -> list[tuple[int, str]]:
        return [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1)
                if any(p.search(line) for p in patterns)]

    # the gate can fail: each kind of reference is caught, the product's own docs are not
    probes = ["see ../" + "shared/x", "the " + "shared/" + "spec folder", "MODEL" + ".md Sec. 3",
              "(CONTROL" + ".md)", "spec/SIL" + ".md", "NAV" + ".md: navigation"]
    assert all(hits(p) for p in probes), [p for p in probes if not hits(p)]
    clean = ["docs/model.md §3", "docs/control.md §8", "docs/sil.md §2", "MY_MODEL" + ".md",
             "SUBMODEL" + ".md", "MODEL" + ".mdx"]
    assert not any(hits(c) for c in clean), [c for c in clean if hits(c)]

    r = subprocess.run(["git", "ls-files", "-z"], cwd=repo_root, capture_output=True,
                       timeout=60)
    assert r.returncode == 0, f"git ls-files failed in {repo_root}: {r.stderr.decode()}"
    files = [f for f in r.stdout.decode().split("\0") if f]
    assert files, "git ls-files listed no files"
    bad: list[str] = []
    scanned = 0
    for f in files:
        path = repo_root / f
        if path.is_symlink():
            text = os.readlink(path)
        elif path.is_file():
            data = path.read_bytes()
            if b"\0" in data:
                continue
            text = data.decode("utf-8", errors="replace")
        else:  # deleted in the working tree
            continue
        scanned += 1
        bad += [f"{f}:{n}: {line}" for n, line in hits(text)]
    assert not bad, ("references outside the repository (cite docs/model.md, docs/control.md, "
                     "docs/sil.md instead):\n" + "\n".join(bad))
    print(f"[ figure ] outside-reference gate: {scanned} tracked text files, none refers to "
          f"the spec folder beside the repository")


def test_docs_are_method_not_diary(repo_root: Path) -> None:
    """docs/ and README.md describe method; measured figures live in files that commands write.
    No doc names a commit of this repository (7 to 40 hex digits that `git cat-file` resolves
    to a commit), a calendar date, an issue number, or an absolute path of a checkout; no
    record under docs/ (JSON) holds an absolute path into a checkout (a path that ends in one of
    the repository's top folders, e.g. /work/other/harness/..., whatever the checkout's place).
    The patterns are shown to catch probes first."""
    import re

    # the full hash: a 7-digit abbreviation can be all decimal digits, which the pattern
    # (a hex word with a letter) rightly does not take for a commit
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_root,
                          capture_output=True, text=True, check=True).stdout.strip()
    parent = str(repo_root.resolve().parent)
    tops = sorted(p.name for p in repo_root.iterdir() if p.is_dir() and not p.name.startswith("."))
    into_checkout = re.compile(r"(?<![\w.~-])/(?:[\w.-]+/)+(?:" + "|".join(map(re.escape, tops))
                               + r")/")
    date = re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b|\b\d{1,2} (?:January|February|March|April|"
                      r"May|June|July|August|September|October|November|December) 20\d\d\b")
    issue = re.compile(r"\bissues? #?\d+\b", re.I)
    hexw = re.compile(r"\b[0-9a-f]{7,40}\b")

    def is_commit(h: str) -> bool:
        r = subprocess.run(["git", "cat-file", "-e", f"{h}^{{commit}}"], cwd=repo_root,
                           capture_output=True)
        return r.returncode == 0

    def problems(text: str) -> list[str]:
        out = [m.group(0) for m in date.finditer(text)]
        out += [m.group(0) for m in issue.finditer(text)]
        out += [h for h in set(hexw.findall(text)) if re.search(r"[a-f]", h) and is_commit(h)]
        out += [m.group(0) + "..." for m in into_checkout.finditer(text)]
        return out

    probes = [f"measured at {head}", "run on 12 December 2026", "on 2026-12-12",
              "(issue 8)", f"{parent}/other-checkout/harness/x.json"]
    assert all(problems(p) for p in probes), [p for p in probes if not problems(p)]
    assert not problems("docs/model.md §3, 9 332 bytes, seed 20261212, 0x40004000, --out "
                        "/tmp/paper.tbl, runs/study-<UTC>/study.md")

    docs = sorted((repo_root / "docs").rglob("*.md")) + [repo_root / "README.md"]
    records = sorted((repo_root / "docs").rglob("*.json"))
    bad = []
    for f in docs:
        bad += [f"{f.relative_to(repo_root)}: {p}" for p in problems(f.read_text("utf-8"))]
    for f in records:
        t = f.read_text("utf-8")
        bad += [f"{f.relative_to(repo_root)}: {m.group(0)}..." for m in into_checkout.finditer(t)]
    assert not bad, "docs with commit hashes, dates, issue numbers or absolute paths:\n" + \
        "\n".join(bad)
