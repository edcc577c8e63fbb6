#!/usr/bin/env python3
"""Mutation testing of the ROS-free core: do the unit tests notice a one-line bug?

A dev tool, not part of the test suite (a full run takes tens of minutes). It generates
single-line mutants of the core modules (``MODULES``) with the operators of ``OPERATORS``,
applies each one alone to a copy of the package tree in a temporary directory (the work tree is
never written), runs the module's ROS-free unit tests against the copy (``-m "not ros"``, first
failure stops, per-mutant timeout) and reports killed / survived / timeout per module and the
list of survivors. docs/testing.md describes the method and keeps the latest result.

    source scripts/env.sh
    nice python scripts/mutation_test.py                      # the default sample
    nice python scripts/mutation_test.py --per-module 0       # every mutant (slow)
    python scripts/mutation_test.py --list --module stream_monitor   # show mutants, run nothing
    python scripts/mutation_test.py --module timing --json out.json
    nice -n 10 python scripts/mutation_test.py --io --sample 30 --seed 4103 \
        --exclude earlier.json --json out.json      # issue 24's pooled sample of 30
    python scripts/mutation_test.py --mutant mcap_scan#168     # re-run one mutant

Mutants are generated in function and method bodies and for numeric module constants (never in
docstrings, f-strings, exception messages, annotations, dataclass field declarations or
decorators); each mutant changes one AST node on one source line. The sample is a seeded shuffle
(``--seed``), so a run is reproducible and a new seed gives a fresh set: ``--per-module`` of each
module, or ``--sample N`` drawn from the chosen modules' mutants pooled (``--exclude`` leaves out
an earlier run's).
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import queue
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pdsr_common", "pdsr_control", "pdsr_driver", "pdsr_sim", "pdsr_studies",
            "pdsr_bag", "pdsr_cli")
"""Packages whose copy comes first on PYTHONPATH (it shadows the built packages)."""

_SIM = "src/pdsr_sim/test/"
_CTL = "src/pdsr_control/test/"
_DRV = "src/pdsr_driver/test/"
_BAG = "src/pdsr_bag/test/"
_COM = "src/pdsr_common/test/"
_CLI = "src/pdsr_cli/test/"
_FUZZ = "test/test_fuzz_frames.py"  # the malformed-frame corpus through the codecs and guard
_BAG_TESTS = (_BAG + "test_bag_units.py", _BAG + "test_bag_io.py", _BAG + "test_bag_repair.py",
              _BAG + "test_bag_integrity.py")
_FILTERS = "test_filters_and_limits.py"
_DOCS = "test/test_parameter_docs.py"  # the documented defaults (of the modules' schemas)
MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    # name: (source file, the ROS-free unit tests that cover it)
    "kernels": ("src/pdsr_sim/pdsr_sim/kernels.py",
                (_SIM + "test_kernels.py", _SIM + "test_model_symbolic.py",
                 _SIM + "test_physics.py", _SIM + "test_simulator.py")),
    "plant_model": ("src/pdsr_sim/pdsr_sim/plant_model.py",
                    (_SIM + "test_kernels.py", _SIM + "test_model_symbolic.py",
                     _SIM + "test_physics.py", _SIM + "test_simulator.py")),
    "simulator": ("src/pdsr_sim/pdsr_sim/simulator.py",
                  (_SIM + "test_simulator.py", _SIM + "test_physics.py",
                   _SIM + "test_sensor_plant.py", _DOCS)),
    "slope_profiles": ("src/pdsr_sim/pdsr_sim/slope_profiles.py",
                       (_SIM + "test_slope_profiles.py", _SIM + "test_simulator.py", _DOCS)),
    "sensors": ("src/pdsr_sim/pdsr_sim/sensors.py",
                (_SIM + "test_sensors.py", _SIM + "test_sensor_plant.py", _DOCS)),
    "tsmc": ("src/pdsr_control/pdsr_control/tsmc.py",
             (_CTL + "test_tsmc.py", _CTL + "test_implicit_law.py", _CTL + _FILTERS,
              _CTL + "test_position_hold.py", _DOCS)),
    "smc": ("src/pdsr_control/pdsr_control/smc.py",
            (_CTL + "test_smc.py", _CTL + "test_implicit_law.py", _CTL + _FILTERS,
             _CTL + "test_position_hold.py", _DOCS)),
    "sliding": ("src/pdsr_control/pdsr_control/sliding.py",
                (_CTL + "test_sliding.py", _CTL + "test_implicit_step.py",
                 _CTL + "test_implicit_law.py", _CTL + _FILTERS)),
    "controller_base": ("src/pdsr_control/pdsr_control/controller_base.py",
                        (_CTL + "test_tsmc.py", _CTL + "test_smc.py",
                         _CTL + "test_position_hold.py", _CTL + "test_implicit_law.py",
                         _CTL + _FILTERS, _DOCS)),
    "controller_model": ("src/pdsr_control/pdsr_control/controller_model.py",
                         (_CTL + "test_controller_model.py", _CTL + "test_tsmc.py",
                          _CTL + "test_smc.py", _DOCS)),
    "metrics": ("src/pdsr_studies/pdsr_studies/metrics.py",
                ("src/pdsr_studies/test/test_metrics.py",)),
    "stream_monitor": ("src/pdsr_control/pdsr_control/stream_monitor.py",
                       (_CTL + "test_stream_monitor.py",)),
    "sample_period": ("src/pdsr_control/pdsr_control/sample_period.py",
                      (_CTL + "test_sample_period.py", _CTL + "test_implicit_law.py")),
    "driver_core": ("src/pdsr_driver/pdsr_driver/core.py",
                    (_DRV + "test_core.py", _DRV + "test_commander.py")),
    "commander": ("src/pdsr_driver/pdsr_driver/commander.py",
                  (_DRV + "test_commander.py", _DRV + "test_core.py")),
    "timing": ("src/pdsr_driver/pdsr_driver/timing.py", (_DRV + "test_core.py",)),
    # the I/O code: the CDR codecs and the bag writer, reader, integrity walk and repair
    "cdr": ("src/pdsr_common/pdsr_common/cdr.py",
            (_COM + "test_cdr.py", _COM + "test_frame_guard.py", _FUZZ)),
    "frame_guard": ("src/pdsr_common/pdsr_common/frame_guard.py",
                    (_COM + "test_frame_guard.py", _FUZZ)),
    "bag_io": ("src/pdsr_bag/pdsr_bag/bag_io.py", _BAG_TESTS),
    "mcap_scan": ("src/pdsr_bag/pdsr_bag/mcap_scan.py",
                  (_BAG + "test_mcap_scan.py", _BAG + "test_bag_repair.py",
                   _BAG + "test_bag_integrity.py")),
    "bag_reindex": ("src/pdsr_bag/pdsr_bag/bag_reindex.py",
                    (_BAG + "test_bag_repair.py", _BAG + "test_bag_integrity.py")),
    # the CLI's decoders: echo's YAML and ros2 topic echo's path from a frame to its text
    "message_yaml": ("src/pdsr_cli/pdsr_cli/message_yaml.py",
                     (_CLI + "test_message_yaml.py", _CLI + "test_topic_echo.py")),
    "cli_topic": ("src/pdsr_cli/pdsr_cli/topic.py",
                  (_CLI + "test_topic_echo.py", _CLI + "test_topic_qos.py")),
}
FUNCTIONS: dict[str, frozenset[str]] = {
    "cli_topic": frozenset({"echo", "_check_field", "_topic_type", "_subscription_qos"}),
}
"""Modules mutated only in these functions (with the functions nested in them and the numeric
module constants they read); the rest of topic.py (list, hz, info) is graph queries that only
the DDS tests reach."""
PROTOCOL_AND_IO = ("driver_core", "commander", "timing", "stream_monitor", "frame_guard", "cdr",
                   "bag_io", "mcap_scan", "bag_reindex", "message_yaml", "cli_topic")
"""The modules of issue 24's target (``--io``): the protocol code and the I/O code."""

DEFAULT_MARKERS = "not ros and not slow"
"""The tests run against a mutant: the fast tier's (scripts/test.sh --fast)."""
JITTED = frozenset({"kernels"})
"""Modules whose functions numba compiles (with ``cache=True``)."""

OPERATORS = {
    "compare": "a comparison flipped: < <=, > >=, == !=, is / is not, in / not in",
    "binop": "an arithmetic operator swapped: + -, * /, // /, ** *, % //",
    "augassign": "the operator of an augmented assignment swapped (+= -=, ...)",
    "unary": "a unary minus or a `not` removed",
    "negate": "`not` added to the condition of an if/while/ternary/assert",
    "boolop": "`and` <-> `or`",
    "constant": "a number changed (0 -> 1, an int k -> k + 1, a float x -> 2 x) or True <-> False",
    "delete": "a statement replaced by `pass` (assignment, call, raise, augmented assignment)",
    "return": "`return VALUE` -> `return None`",
}

_COMPARE_SWAP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
                 ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is,
                 ast.In: ast.NotIn, ast.NotIn: ast.In}
_BINOP_SWAP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
               ast.FloorDiv: ast.Div, ast.Pow: ast.Mult, ast.Mod: ast.FloorDiv}
_OP_TEXT = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
            ast.NotEq: "!=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
            ast.NotIn: "not in", ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/",
            ast.FloorDiv: "//", ast.Pow: "**", ast.Mod: "%", ast.And: "and", ast.Or: "or"}


@dataclass(frozen=True)
class Mutant:
    """One change of one AST node: ``index`` is its place in the walk of ``module``."""

    module: str
    index: int
    line: int
    operator: str
    description: str


def _changed_number(value: int | float) -> int | float:
    if isinstance(value, int):
        return value + 1
    return 1.0 if value == 0.0 else 2.0 * value


def _skip_children(node: ast.AST) -> bool:
    """Nodes whose insides are not mutated: messages, annotations, f-strings."""
    return isinstance(node, ast.JoinedStr)


def _sites(node: ast.AST) -> Iterator[tuple[ast.AST, str, str]]:
    """(node, operator, description) for every mutation of ``node`` itself."""
    if isinstance(node, ast.Compare):
        for i, op in enumerate(node.ops):
            if type(op) in _COMPARE_SWAP:
                new = _COMPARE_SWAP[type(op)]
                yield node, f"compare:{i}", f"{_OP_TEXT[type(op)]} -> {_OP_TEXT[new]}"
    elif isinstance(node, ast.BinOp) and type(node.op) in _BINOP_SWAP:
        new = _BINOP_SWAP[type(node.op)]
        yield node, "binop", f"{_OP_TEXT[type(node.op)]} -> {_OP_TEXT[new]}"
    elif isinstance(node, ast.AugAssign) and type(node.op) in _BINOP_SWAP:
        new = _BINOP_SWAP[type(node.op)]
        yield node, "augassign", f"{_OP_TEXT[type(node.op)]}= -> {_OP_TEXT[new]}="
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
        yield node, "unary", "unary " + ("-" if isinstance(node.op, ast.USub) else "not")\
            + " removed"
    elif isinstance(node, ast.BoolOp):
        new = "or" if isinstance(node.op, ast.And) else "and"
        yield node, "boolop", f"{_OP_TEXT[type(node.op)]} -> {new}"
    elif isinstance(node, ast.Constant) and type(node.value) in (int, float, bool):
        if isinstance(node.value, bool):
            yield node, "constant", f"{node.value} -> {not node.value}"
        else:
            yield node, "constant", f"{node.value!r} -> {_changed_number(node.value)!r}"
    if isinstance(node, (ast.If, ast.While, ast.IfExp, ast.Assert)):
        yield node, "negate", "not added to the condition"
    if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign, ast.Expr, ast.Raise)) and \
            not (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)):
        yield node, "delete", "statement -> pass"
    if isinstance(node, ast.Return) and node.value is not None and not (
            isinstance(node.value, ast.Constant) and node.value.value is None):
        yield node, "return", "return VALUE -> return None"


def _walk_function(node: ast.AST) -> Iterator[ast.AST]:
    """The mutable nodes of a function body, in a fixed order."""
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
        body = node.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body = body[1:]  # the docstring
        for statement in body:
            yield from _walk_function(statement)
        return
    if isinstance(node, ast.Raise):
        yield node  # deleted as a whole; its message is not mutated
        return
    if isinstance(node, ast.Lambda):
        yield from _walk_function(node.body)
        return
    yield node
    if _skip_children(node):
        return
    for field, value in ast.iter_fields(node):
        if field in ("annotation", "returns", "decorator_list", "type_comment"):
            continue
        children = value if isinstance(value, list) else [value]
        for child in children:
            if isinstance(child, ast.AST):
                yield from _walk_function(child)


def _mutable_nodes(tree: ast.Module, functions: frozenset[str] | None = None) -> Iterator[ast.AST]:
    """Every function's mutable nodes and the numeric module constants; with ``functions``,
    only those functions' (nested ones included) and the constants they read by name."""
    chosen = [node for node in ast.walk(tree)
              if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and
              node.name not in ("__repr__", "__str__") and
              (functions is None or node.name in functions)]
    for node in chosen:
        yield from _walk_function(node)
    read = None if functions is None else {
        name.id for node in chosen for name in ast.walk(node) if isinstance(name, ast.Name)}
    for statement in tree.body:  # module constants: NAME = number
        if isinstance(statement, ast.Assign) and isinstance(statement.value, ast.Constant) and \
                type(statement.value.value) in (int, float) and (
                    read is None or any(isinstance(target, ast.Name) and target.id in read
                                        for target in statement.targets)):
            yield statement.value


def _dedup(nodes: Iterator[ast.AST]) -> list[ast.AST]:
    seen: set[int] = set()
    result = []
    for node in nodes:
        if id(node) not in seen:  # nested functions are walked from both parents
            seen.add(id(node))
            result.append(node)
    return result


def _site_list(tree: ast.Module, functions: frozenset[str] | None = None
               ) -> list[tuple[ast.AST, str, str]]:
    return [site for node in _dedup(_mutable_nodes(tree, functions)) for site in _sites(node)]


def _first_line(text: str | None, width: int = 70) -> str:
    line = (text or "").strip().splitlines()[0] if (text or "").strip() else ""
    return line if len(line) <= width else line[:width - 3] + "..."


def _segment(lines: list[bytes], node: ast.AST) -> str:
    """The first source line of ``node`` (``ast.get_source_segment`` splits the whole source
    on every call; the offsets are of UTF-8 bytes)."""
    line = lines[node.lineno - 1]
    end = node.end_col_offset if node.end_lineno == node.lineno else len(line)
    return line[node.col_offset:end].decode("utf-8", errors="replace")


def generate(module: str, source: str, functions: frozenset[str] | None = None) -> list[Mutant]:
    """Every mutant of ``source`` (the module ``module``; only in ``functions`` if given), in a
    fixed order."""
    tree = ast.parse(source)
    lines = source.encode("utf-8").splitlines()
    return [Mutant(module, index, node.lineno, operator.split(":")[0],
                   f"{description}: {_first_line(_segment(lines, node))}")
            for index, (node, operator, description)
            in enumerate(_site_list(tree, functions))]


def _apply_site(node: ast.AST, operator: str) -> ast.AST | None:
    """Mutate ``node`` in place; returns a replacement node for statement/expression swaps."""
    kind, _, arg = operator.partition(":")
    if kind == "compare":
        i = int(arg)
        node.ops[i] = _COMPARE_SWAP[type(node.ops[i])]()
    elif kind in ("binop", "augassign"):
        node.op = _BINOP_SWAP[type(node.op)]()
    elif kind == "unary":
        return node.operand
    elif kind == "boolop":
        node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
    elif kind == "constant":
        node.value = (not node.value) if isinstance(node.value, bool) \
            else _changed_number(node.value)
    elif kind == "negate":
        node.test = ast.UnaryOp(op=ast.Not(), operand=node.test)
    elif kind == "delete":
        return ast.Pass()
    elif kind == "return":
        node.value = ast.Constant(value=None)
    return None


class _Replace(ast.NodeTransformer):
    def __init__(self, target: ast.AST, replacement: ast.AST) -> None:
        self.target = target
        self.replacement = replacement

    def generic_visit(self, node: ast.AST) -> ast.AST:
        if node is self.target:
            return ast.copy_location(self.replacement, node)
        return super().generic_visit(node)


def mutate(source: str, index: int, functions: frozenset[str] | None = None) -> str:
    """``source`` with mutant number ``index`` (of :func:`generate` with the same
    ``functions``) applied (as unparsed Python)."""
    tree = ast.parse(source)
    node, operator, _ = _site_list(tree, functions)[index]
    replacement = _apply_site(node, operator)
    if replacement is not None:
        tree = _Replace(node, replacement).visit(tree)
    return ast.unparse(ast.fix_missing_locations(tree))


# -- running ------------------------------------------------------------------------------------
@dataclass
class Result:
    mutant: Mutant
    status: str  # killed, survived, timeout
    seconds: float


def _pytest(scratch: Path, tests: tuple[str, ...], timeout: float, cache_dir: Path,
            markers: str = DEFAULT_MARKERS) -> tuple[str, float]:
    first = os.pathsep.join(str(scratch / "src" / package) for package in PACKAGES)
    env = dict(os.environ, PYTHONPATH=f"{first}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               PYTHONDONTWRITEBYTECODE="1", NUMBA_CACHE_DIR=str(cache_dir))
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-m", markers, "-p",
               "no:cacheprovider", "--no-header", "-o", "addopts=--import-mode=importlib",
               *tests]
    start = time.monotonic()
    try:
        done = subprocess.run(command, cwd=scratch, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, timeout=timeout,
                              start_new_session=True)
    except subprocess.TimeoutExpired:
        return "timeout", time.monotonic() - start
    # 1: a test failed; 2: collection failed (the mutant breaks an import)
    status = {0: "survived", 1: "killed", 2: "killed"}.get(done.returncode,
                                                           f"error:{done.returncode}")
    return status, time.monotonic() - start


COPIED = ("src", "config", "docs", "test", "scripts", "conftest.py", "pyproject.toml")
"""What the scratch copy of the repository holds: the sources and everything the unit tests
read (the package tests' conftest.py files put their package's directory first on sys.path, so
the tests must run in the copy, not against it)."""


def _prepare_scratch(scratch: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build", ".pytest_cache",
                                    "*.png", "*.svg")
    scratch.mkdir(parents=True)
    for name in COPIED:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, scratch / name, ignore=ignore)
        else:
            shutil.copy2(ROOT / name, scratch / name)


def module_mutants(module: str) -> list[Mutant]:
    """Every mutant of ``module`` (a key of :data:`MODULES`) as the tool mutates it."""
    return generate(module, (ROOT / MODULES[module][0]).read_text(), FUNCTIONS.get(module))


def mutant_key(mutant: Mutant | dict) -> tuple[str, str, str]:
    """What identifies a mutant across runs and line shifts: module, operator, description
    (the description holds the mutated source line)."""
    if isinstance(mutant, dict):
        return mutant["module"], mutant["operator"], mutant["description"]
    return mutant.module, mutant.operator, mutant.description


def select(modules: list[str], per_module: int, seed: int, sample: int = 0,
           exclude: frozenset[tuple[str, str, str]] = frozenset()) -> dict[str, list[Mutant]]:
    """The mutants to run, per module in index order: ``per_module`` of each module (a shuffle
    seeded by ``seed`` and the module's name; 0: all), or with ``sample`` > 0 that many drawn
    from all of ``modules``' mutants pooled (a shuffle seeded by ``seed``), leaving out the
    mutants whose :func:`mutant_key` is in ``exclude`` (an earlier sample's)."""
    everything = {module: [m for m in module_mutants(module) if mutant_key(m) not in exclude]
                  for module in modules}
    if sample > 0:
        pool = [m for module in modules for m in everything[module]]
        random.Random(f"{seed}:pooled").shuffle(pool)
        drawn = pool[:sample]
        return {module: sorted((m for m in drawn if m.module == module), key=lambda m: m.index)
                for module in modules if any(m.module == module for m in drawn)}
    chosen = {}
    for module in modules:
        mutants = list(everything[module])
        random.Random(f"{seed}:{module}").shuffle(mutants)
        if per_module > 0:
            mutants = sorted(mutants[:per_module], key=lambda m: m.index)
        chosen[module] = mutants
    return chosen


def run(selection: dict[str, list[Mutant]], timeout_factor: float, jobs: int = 1,
        markers: str = DEFAULT_MARKERS, log=print) -> list[Result]:
    """Run the mutants of ``selection`` (module -> mutants) one at a time; ``jobs`` mutants at
    once, each in a scratch copy of its own."""
    results: list[Result] = []
    with tempfile.TemporaryDirectory(prefix="pdsr-mutation-") as tmp, \
            ThreadPoolExecutor(max_workers=jobs) as pool:
        workers = [Path(tmp) / f"worker{i}" for i in range(jobs)]
        for worker in workers:
            _prepare_scratch(worker / "repo")
        free: queue.SimpleQueue[Path] = queue.SimpleQueue()
        for worker in workers:
            free.put(worker)
        for module, chosen in selection.items():
            path, tests = MODULES[module]
            original = (ROOT / path).read_text()
            functions = FUNCTIONS.get(module)
            count = len(generate(module, original, functions))
            # numba caches a compiled function by its source file's stamp only, so a mutant of
            # a module with jitted code gets an empty cache (and its baseline times compiling);
            # the others share a warm cache per worker, which the baseline fills
            jitted = module in JITTED

            def cache_of(worker: Path, jitted: bool = jitted, module: str = module) -> Path:
                return worker / (f"numba-{module}" if jitted else "numba-warm")

            def baseline(worker: Path, tests=tests, cache_of=cache_of) -> tuple[str, float]:
                return _pytest(worker / "repo", tests, 3600.0, cache_of(worker), markers)

            outcomes = list(pool.map(baseline, workers))
            if any(status != "survived" for status, _ in outcomes):
                log(f"[{module}] SKIPPED: the unmutated tests do not pass in the copy "
                    f"({' '.join(tests)})")
                continue
            # the canary: the module raising on import must fail the tests, else they do not
            # run against the copy (or do not import the module) and every mutant would survive
            canary = workers[0] / "repo" / path
            canary.write_text(original + "\nraise RuntimeError('mutation canary')\n")
            try:
                status, _ = _pytest(workers[0] / "repo", tests, 3600.0, cache_of(workers[0]),
                                    markers)
            finally:
                canary.write_text(original)
            if status != "killed":
                log(f"[{module}] SKIPPED: the tests pass with the module broken, so they do "
                    f"not test the copy ({' '.join(tests)})")
                continue
            slowest = max(seconds for _, seconds in outcomes)
            timeout = max(timeout_factor * slowest, slowest + 30.0)
            log(f"[{module}] {len(chosen)} of {count} mutants, tests {slowest:.1f} s, "
                f"timeout {timeout:.0f} s")

            def one(mutant: Mutant, path=path, tests=tests, original=original,
                    cache_of=cache_of, jitted=jitted, timeout=timeout,
                    functions=functions) -> Result:
                worker = free.get()
                target = worker / "repo" / path
                try:
                    if jitted:
                        shutil.rmtree(cache_of(worker), ignore_errors=True)
                    target.write_text(mutate(original, mutant.index, functions))
                    status, seconds = _pytest(worker / "repo", tests, timeout,
                                              cache_of(worker), markers)
                finally:
                    target.write_text(original)
                    if jitted:
                        shutil.rmtree(cache_of(worker), ignore_errors=True)
                    free.put(worker)
                log(f"  {status:8s} {seconds:5.1f} s  {Path(path).name}:{mutant.line} "
                    f"[{mutant.operator}] {mutant.description}")
                return Result(mutant, status, seconds)

            results += sorted(pool.map(one, chosen), key=lambda r: r.mutant.index)
    return results


def summary(results: list[Result]) -> str:
    """The per-module table (markdown) and the survivors."""
    lines = ["| module | mutants | killed | survived | timeout | killed % |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    modules = list(dict.fromkeys(r.mutant.module for r in results))
    for module in [*modules, None]:
        rows = [r for r in results if module is None or r.mutant.module == module]
        counts = {s: sum(r.status == s for r in rows) for s in ("killed", "survived", "timeout")}
        total = len(rows)
        dead = counts["killed"] + counts["timeout"]
        percent = 100.0 * dead / total if total else 0.0
        lines.append(f"| {module or '**all**'} | {total} | {counts['killed']} | "
                     f"{counts['survived']} | {counts['timeout']} | {percent:.0f} |")
    survivors = [r for r in results if r.status not in ("killed", "timeout")]
    if survivors:
        lines += ["", "Survivors:"]
        lines += [f"- {MODULES[r.mutant.module][0]}:{r.mutant.line} [{r.mutant.operator}] "
                  f"{r.mutant.description} ({r.status})" for r in survivors]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--module", action="append", choices=sorted(MODULES),
                        help="a module to mutate (repeat; default all)")
    parser.add_argument("--per-module", type=int, default=20,
                        help="mutants per module, a seeded sample (0: all; default 20)")
    parser.add_argument("--seed", type=int, default=13, help="sample seed (default 13)")
    parser.add_argument("--timeout-factor", type=float, default=4.0,
                        help="per-mutant timeout as a multiple of the unmutated tests' time "
                             "(at least that time + 30 s; default 4)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="mutants tested at once, each in a scratch copy (default 1)")
    parser.add_argument("--markers", default=DEFAULT_MARKERS,
                        help=f"pytest -m expression of the tests run (default {DEFAULT_MARKERS!r})")
    parser.add_argument("--sample", type=int, default=0,
                        help="draw this many mutants from the chosen modules pooled (seeded "
                             "by --seed) instead of --per-module of each")
    parser.add_argument("--io", action="store_true",
                        help="the protocol and I/O modules of issue 24 (added to --module)")
    parser.add_argument("--exclude", type=Path, action="append", default=[],
                        help="a --json file of an earlier run: its mutants are not drawn "
                             "(repeat)")
    parser.add_argument("--mutant", action="append", default=[], metavar="MODULE#INDEX",
                        help="run just this mutant (as --list names it; repeat), e.g. to "
                             "re-check a sample's survivors")
    parser.add_argument("--list", action="store_true",
                        help="print the mutants (with --sample: the sample), run nothing")
    parser.add_argument("--json", type=Path, help="also write the results to this file")
    args = parser.parse_args(argv)
    modules = list(dict.fromkeys([*(args.module or []), *(PROTOCOL_AND_IO if args.io else ())]))
    modules = modules or list(MODULES)
    exclude = frozenset(mutant_key(entry) for path in args.exclude
                        for entry in json.loads(path.read_text()))
    if args.list:
        selection = (select(modules, args.per_module, args.seed, args.sample, exclude)
                     if args.sample > 0 else {module: module_mutants(module)
                                              for module in modules})
        for module, mutants in selection.items():
            for mutant in mutants:
                print(f"{module}#{mutant.index} {Path(MODULES[module][0]).name}:{mutant.line} "
                      f"[{mutant.operator}] {mutant.description}")
        return 0
    # SIGTERM as Ctrl-C: subprocess.run then kills the running pytest, the scratch copy goes
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    lock = threading.Lock()

    def log(line: str) -> None:
        with lock:
            print(line, flush=True)

    if args.mutant:
        selection = {}
        for name in args.mutant:
            module, _, index = name.partition("#")
            if module not in MODULES or not index.isdigit():
                parser.error(f"--mutant {name!r}: MODULE#INDEX expected, as --list prints")
            selection.setdefault(module, []).append(module_mutants(module)[int(index)])
    else:
        selection = select(modules, args.per_module, args.seed, args.sample, exclude)
    results = run(selection, args.timeout_factor, args.jobs, args.markers, log=log)
    print(summary(results))
    if args.json:
        args.json.write_text(json.dumps([dict(asdict(r.mutant), status=r.status,
                                              seconds=round(r.seconds, 2)) for r in results],
                                        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
