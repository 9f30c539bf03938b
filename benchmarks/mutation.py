"""Mutation testing of the learning laws, the master and the analysis (a benchmark, not CI).

Each mutant is one small change of the source (an operator, a comparison, a constant, a
condition, a deleted call), made in a **copy** of the tree (the checkout is never
touched); the tests mapped to its module (:data:`TESTS`, the fast test files that exercise
it) are run against the copy, and the mutant is *killed* when they fail (or time out),
*survives* when they pass. The score per package is ``killed / mutants``.

Usage (from the repository root, with the project's venv)::

    nice -n 10 .venv/bin/python benchmarks/mutation.py                # every mutant, 2 jobs
    nice -n 10 .venv/bin/python benchmarks/mutation.py --jobs 1 --sample 0.3 --seed 1
    nice -n 10 .venv/bin/python benchmarks/mutation.py --modules learning/law.py \\
        --json /tmp/mutation.json                                     # one module
    .venv/bin/python benchmarks/mutation.py --list                    # mutants, no runs
    .venv/bin/python benchmarks/mutation.py --tree /tmp/old-tree      # score another tree
                                                                       # (e.g. git archive)

Why not mutmut 3: it rewrites every function into a trampoline and forks the test
process per mutant, after a full-suite run to map tests to functions; with CasADi's
compiled functions, HDF5 and FMUs loaded in that process this is both slow (the mapping
run is the whole 4-minute suite) and fragile. This script uses mutmut's operator set on
the AST, one fresh pytest process per mutant and an explicit module -> tests mapping.

Operators (mutmut's, on the AST): ``+ - * / // % **`` and ``& | ^ @`` swapped with their
counterpart; comparisons ``< <= > >= == != is is-not in not-in`` swapped with their
neighbour; ``and`` <-> ``or``; ``not x`` -> ``x``; ``-x`` -> ``x``; a number ``n`` ->
``n + 1``; ``True`` <-> ``False``; a string compared with ``==``/``in`` -> ``"XX"``;
augmented assignments ``+= -= *= /=`` swapped; a simple assignment's value -> ``None``;
an expression statement that is a call (``plant.step(...)``) deleted. Not mutated:
docstrings, annotations, ``__all__``, error-message strings, and the arguments of
``raise``/``warnings.warn`` (messages only).
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = Path("src/ilc_cosim")

#: module (relative to src/ilc_cosim) -> the fast test files that exercise it
_LAW_TESTS = ["tests/learning/test_laws.py", "tests/learning/test_in_the_loop.py",
              "tests/analysis/test_learning_map.py", "tests/master/test_analytic.py",
              "tests/learning/test_model_based_config.py", "tests/master/test_trial.py"]
_MASTER_TESTS = ["tests/master/test_trial.py", "tests/master/test_experiment.py",
                 "tests/master/test_analytic.py",
                 "tests/master/test_metrics.py", "tests/learning/test_in_the_loop.py",
                 "tests/master/test_sink.py", "tests/analysis/test_learning_map.py"]
_ANALYSIS_TESTS = ["tests/analysis/test_learning_map.py", "tests/analysis/test_conditions.py",
                   "tests/analysis/test_conditions_parts.py",
                   "tests/analysis/test_growth_prediction.py",
                   "tests/analysis/test_paper_figures.py"]
TESTS: dict[str, list[str]] = {
    "learning/law.py": _LAW_TESTS,
    "learning/gains.py": ["tests/learning/test_laws.py", "tests/learning/test_in_the_loop.py",
                          "tests/analysis/test_conditions.py"],
    "learning/filters.py": ["tests/learning/test_laws.py", "tests/learning/test_in_the_loop.py",
                            "tests/analysis/test_learning_map.py"],
    "learning/model_based.py": ["tests/learning/test_model_based_config.py",
                                "tests/master/test_model_learning.py"],
    # the compiled C loop and FmuPlant's native hooks: last, so killed mutants stop early
    "master/trial.py": [*_MASTER_TESTS, "tests/master/test_native_loop.py"],
    "master/metrics.py": _MASTER_TESTS,
    "master/experiment.py": _MASTER_TESTS,
    "analysis/learning_map.py": _ANALYSIS_TESTS,
    "analysis/growth.py": _ANALYSIS_TESTS,
    "analysis/qfilter_operator.py": _ANALYSIS_TESTS,
    "analysis/conditions.py": _ANALYSIS_TESTS,
}

_SWAP_BIN = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
             ast.FloorDiv: ast.Div, ast.Mod: ast.Mult, ast.Pow: ast.Mult,
             ast.BitAnd: ast.BitOr, ast.BitOr: ast.BitAnd, ast.BitXor: ast.BitOr,
             ast.MatMult: ast.Mult, ast.LShift: ast.RShift, ast.RShift: ast.LShift}
_SWAP_CMP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
             ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is,
             ast.In: ast.NotIn, ast.NotIn: ast.In}
_SWAP_AUG = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult}
_MESSAGE_CALLS = {"warn", "ConfigError", "FmuError", "BuildError", "DivergenceError",
                  "IlcError", "RegressionError", "print", "TypeError", "ValueError"}


@dataclass(frozen=True)
class Mutant:
    module: str
    index: int  # position in the module's list of mutation points
    line: int
    kind: str
    text: str  # the mutated source line, for the report


def _skip_ids(tree: ast.Module) -> set[int]:
    """ids of nodes never mutated: docstrings, annotations, __all__, messages."""
    skip: set[int] = set()

    def mark(node: ast.AST | None) -> None:
        if node is not None:
            skip.update(id(n) for n in ast.walk(node))

    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and isinstance(
                getattr(body[0], "value", None), ast.Constant) and isinstance(
                body[0].value.value, str):
            mark(body[0])
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            mark(node.returns)
            for a in [*node.args.args, *node.args.kwonlyargs, *node.args.posonlyargs,
                      node.args.vararg, node.args.kwarg]:
                if a is not None:
                    mark(a.annotation)
        if isinstance(node, ast.AnnAssign):
            mark(node.annotation)
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            mark(node)
        if isinstance(node, ast.Raise):
            mark(node)
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in _MESSAGE_CALLS:
                mark(node)
        if isinstance(node, ast.JoinedStr):
            mark(node)
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and (
                node.test.id == "TYPE_CHECKING"):
            mark(node)
    return skip


def _points(tree: ast.Module) -> list[tuple[ast.AST, str]]:
    """Every mutation point of ``tree`` as ``(node, kind)``, in a stable order."""
    skip = _skip_ids(tree)
    compared: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare) and id(node) not in skip:
            for sub in [node.left, *node.comparators]:
                for n in ast.walk(sub):
                    compared.add(id(n))
    out: list[tuple[ast.AST, str]] = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.BinOp) and type(node.op) in _SWAP_BIN:
            out.append((node, "binop"))
        elif isinstance(node, ast.AugAssign) and type(node.op) in _SWAP_AUG:
            out.append((node, "augassign"))
        elif isinstance(node, ast.Compare):
            for i, op in enumerate(node.ops):
                if type(op) in _SWAP_CMP:
                    out.append((node, f"compare:{i}"))
        elif isinstance(node, ast.BoolOp):
            out.append((node, "boolop"))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.Not, ast.USub)):
            out.append((node, "unary"))
        elif isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                out.append((node, "bool"))
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                out.append((node, "number"))
            elif isinstance(v, str) and id(node) in compared:
                out.append((node, "string"))
        elif isinstance(node, ast.Assign) and len(node.targets) == 1 and not (
                isinstance(node.value, ast.Constant) and node.value.value is None):
            out.append((node, "assign-none"))
        elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Call):
            out.append((node, "delete-call"))
    return out


def _mutate(node: ast.AST, kind: str) -> None:
    """Apply ``kind`` to ``node`` in place."""
    if kind == "binop":
        node.op = _SWAP_BIN[type(node.op)]()
    elif kind == "augassign":
        node.op = _SWAP_AUG[type(node.op)]()
    elif kind.startswith("compare:"):
        i = int(kind.split(":")[1])
        node.ops[i] = _SWAP_CMP[type(node.ops[i])]()
    elif kind == "boolop":
        node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
    elif kind == "unary":
        # replace by the operand: done by the caller through _Replace
        raise AssertionError("unary handled by the transformer")
    elif kind == "bool":
        node.value = not node.value
    elif kind == "number":
        node.value = node.value + 1
    elif kind == "string":
        node.value = "XX" + node.value + "XX"
    elif kind == "assign-none":
        node.value = ast.Constant(None)
    else:
        raise AssertionError(kind)


class _Replace(ast.NodeTransformer):
    def __init__(self, target: ast.AST, kind: str) -> None:
        self.target, self.kind = target, kind

    def visit(self, node: ast.AST) -> ast.AST:
        if node is self.target:
            if self.kind == "unary":
                return node.operand
            if self.kind == "delete-call":
                return ast.copy_location(ast.Pass(), node)
            _mutate(node, self.kind)
            return node
        return self.generic_visit(node)


def mutants_of(module: str, tree_root: Path) -> list[Mutant]:
    source = (tree_root / PKG / module).read_text()
    lines = source.splitlines()
    tree = ast.parse(source)
    out = []
    for i, (node, kind) in enumerate(_points(tree)):
        line = getattr(node, "lineno", 0)
        out.append(Mutant(module, i, line, kind, lines[line - 1].strip() if line else ""))
    return out


def mutated_source(m: Mutant, tree_root: Path) -> str:
    tree = ast.parse((tree_root / PKG / m.module).read_text())
    node, kind = _points(tree)[m.index]
    assert kind == m.kind and getattr(node, "lineno", 0) == m.line
    new = _Replace(node, kind).visit(copy.copy(tree))
    ast.fix_missing_locations(new)
    return ast.unparse(new)


def _copy_tree(src: Path, dst: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".venv", ".git", "fmus", "runs",
                                    "reports", "*.egg-info", ".hypothesis", ".pytest_cache",
                                    "docs", "sweeps")
    for name in ("src", "tests", "casadi_models", "pyproject.toml"):
        p = src / name
        if p.is_dir():
            shutil.copytree(p, dst / name, ignore=ignore)
        elif p.is_file():
            shutil.copy2(p, dst / name)


def _pytest(tree: Path, tests: list[str], env: dict, timeout: float) -> tuple[str, float]:
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           "--rootdir", str(tree), *[t for t in tests if (tree / t).exists()]]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    status = {0: "passed", 1: "failed"}.get(proc.returncode, f"error{proc.returncode}")
    return status, time.perf_counter() - t0


def _env(tree: Path, scratch: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tree / "src"), str(tree), str(tree / "tests")])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["ILC_COSIM_CACHE"] = str(scratch / "cache")
    env["ILC_COSIM_FMU_DIR"] = str(scratch / "fmus")
    env["OMP_NUM_THREADS"] = "1"
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tree", type=Path, default=ROOT,
                    help="source tree to mutate and test (default: this checkout, copied)")
    ap.add_argument("--tests-from", type=Path, default=None,
                    help="take tests/ from this tree instead (e.g. old tests, new source)")
    ap.add_argument("--modules", nargs="*", default=sorted(TESTS))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--sample", type=float, default=1.0,
                    help="fraction of each module's mutants to run (uniform, --seed)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout-factor", type=float, default=4.0)
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--json", type=Path, default=None, help="write every result here")
    args = ap.parse_args(argv)

    tree_root = args.tree.resolve()
    all_mutants = {m: mutants_of(m, tree_root) for m in args.modules}
    rng = random.Random(args.seed)
    chosen: list[Mutant] = []
    for ms in all_mutants.values():
        if args.sample < 1.0:
            ms = sorted(rng.sample(ms, max(1, round(args.sample * len(ms)))),
                        key=lambda m: m.index)
        chosen += ms
    if args.list:
        for m in chosen:
            print(f"{m.module}:{m.line} [{m.kind}] {m.text}")
        print(f"{len(chosen)} mutants")
        return 0

    scratch = Path(tempfile.mkdtemp(prefix="ilc_mutation_"))
    results: list[dict] = []
    try:
        # one clean copy per job; a mutant overwrites one file and restores it afterwards
        copies = []
        for j in range(max(1, args.jobs)):
            dst = scratch / f"tree{j}"
            dst.mkdir()
            _copy_tree(tree_root, dst)
            if args.tests_from is not None:
                shutil.rmtree(dst / "tests")
                _copy_tree_tests = args.tests_from.resolve() / "tests"
                shutil.copytree(_copy_tree_tests, dst / "tests",
                                ignore=shutil.ignore_patterns("__pycache__"))
            copies.append(dst)
        env = _env(copies[0], scratch)
        # baseline: the mapped tests pass on the unmutated tree, and how long they take
        base: dict[str, float] = {}
        for module in args.modules:
            status, secs = _pytest(copies[0], TESTS[module], env, 3600)
            if status != "passed":
                print(f"{module}: its tests do not pass on the unmutated tree ({status})")
                return 2
            base[module] = secs
            print(f"baseline {module}: {secs:.1f} s", flush=True)

        free = list(range(len(copies)))
        import threading

        lock = threading.Lock()

        def run(m: Mutant) -> dict:
            with lock:
                j = free.pop()
            tree = copies[j]
            path = tree / PKG / m.module
            original = path.read_text()
            try:
                path.write_text(mutated_source(m, tree_root))
                status, secs = _pytest(tree, TESTS[m.module], _env(tree, scratch),
                                       args.timeout_factor * base[m.module] + 30)
            finally:
                path.write_text(original)
                with lock:
                    free.append(j)
            outcome = "survived" if status == "passed" else "killed"
            rec = {**asdict(m), "status": status, "outcome": outcome, "seconds": secs}
            if outcome == "survived":
                print(f"SURVIVED {m.module}:{m.line} [{m.kind}] {m.text}", flush=True)
            return rec

        t0 = time.perf_counter()
        with ThreadPoolExecutor(max_workers=len(copies)) as pool:
            for i, rec in enumerate(pool.map(run, chosen), 1):
                results.append(rec)
                if i % 20 == 0:
                    print(f"{i}/{len(chosen)} mutants, {time.perf_counter() - t0:.0f} s",
                          flush=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    print("\npackage / module              mutants  killed  survived  score")
    by_pkg: dict[str, list[dict]] = {}
    for rec in results:
        by_pkg.setdefault(rec["module"].split("/")[0], []).append(rec)
        by_pkg.setdefault(rec["module"], []).append(rec)
    for key in sorted(by_pkg, key=lambda k: (k.split("/")[0], "/" in k, k)):
        recs = by_pkg[key]
        killed = sum(r["outcome"] == "killed" for r in recs)
        print(f"{key:30s} {len(recs):7d} {killed:7d} {len(recs) - killed:9d}  "
              f"{killed / len(recs):6.1%}")
    total_killed = sum(r["outcome"] == "killed" for r in results)
    print(f"{'total':30s} {len(results):7d} {total_killed:7d} "
          f"{len(results) - total_killed:9d}  {total_killed / max(1, len(results)):6.1%}")
    if args.json is not None:
        args.json.write_text(json.dumps({"argv": sys.argv[1:], "sample": args.sample,
                                         "seed": args.seed, "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
