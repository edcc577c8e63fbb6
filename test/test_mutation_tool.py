"""The mutant generator of scripts/mutation_test.py (the dev tool; docs/testing.md)."""

from __future__ import annotations

import ast
from collections import Counter

import mutation_test  # scripts/ is on sys.path (the repository's conftest.py)
import pytest
from mutation_test import FUNCTIONS, MODULES, ROOT, generate, mutant_key, mutate, select

SOURCE = '''"""Module docstring: never mutated."""
LIMIT = 3


def f(a, b):
    """Function docstring: never mutated."""
    if a > b and not b:
        return a + 1
    if a == 0:
        raise ValueError(f"a is {a + 1}")
    return -b
'''
# The sites by hand, in the order of the walk (statements top-down, then their parts):
#   line 7: negate the if; boolop `and`; compare `>`; unary `not`
#   line 8: return -> None; binop `+`; constant 1
#   line 9: negate the if; compare `==`; constant 0
#   line 10: delete the raise (its f-string message is left alone)
#   line 11: return -> None; unary `-`
#   line 2: the module constant 3
EXPECTED = [(7, "negate"), (7, "boolop"), (7, "compare"), (7, "unary"),
            (8, "return"), (8, "binop"), (8, "constant"),
            (9, "negate"), (9, "compare"), (9, "constant"),
            (10, "delete"),
            (11, "return"), (11, "unary"),
            (2, "constant")]


def _function(source: str):
    namespace: dict = {}
    exec(compile(source, "<mutant>", "exec"), namespace)
    return namespace


def test_the_sites_of_a_small_module_are_those_counted_by_hand():
    mutants = generate("example", SOURCE)
    assert [(m.line, m.operator) for m in mutants] == EXPECTED
    assert [m.index for m in mutants] == list(range(len(EXPECTED)))


def test_each_mutant_changes_exactly_the_behaviour_it_names():
    original = _function(SOURCE)["f"]
    # f(2, 0): 2 > 0 and not 0 -> 2 + 1 = 3; f(1, 1): 1 > 1 false, 1 == 0 false -> -1;
    # f(0, 1): 0 > 1 false, 0 == 0 -> raise.
    assert original(2, 0) == 3 and original(1, 1) == -1
    with pytest.raises(ValueError):
        original(0, 1)
    by_site = {(m.line, m.operator): m.index for m in generate("example", SOURCE)}
    compare = _function(mutate(SOURCE, by_site[(7, "compare")]))["f"]  # a >= b
    assert compare(1, 0) == 2 and compare(0, 0) == 1  # 0 >= 0 and not 0 -> 0 + 1
    boolop = _function(mutate(SOURCE, by_site[(7, "boolop")]))["f"]  # a > b or not b
    assert boolop(3, 1) == 4 and boolop(1, 1) == -1
    binop = _function(mutate(SOURCE, by_site[(8, "binop")]))["f"]  # a - 1
    assert binop(2, 0) == 1
    constant = _function(mutate(SOURCE, by_site[(8, "constant")]))["f"]  # a + 2
    assert constant(2, 0) == 4
    deleted = _function(mutate(SOURCE, by_site[(10, "delete")]))["f"]  # no raise: -b
    assert deleted(0, 1) == -1
    returned = _function(mutate(SOURCE, by_site[(11, "return")]))["f"]
    assert returned(1, 1) is None
    minus = _function(mutate(SOURCE, by_site[(11, "unary")]))["f"]  # return b
    assert minus(1, 1) == 1
    negated = _function(mutate(SOURCE, by_site[(7, "negate")]))["f"]
    assert negated(2, 0) == -0 and negated(1, 1) == 2  # not (1 > 1 and ...) -> 1 + 1
    module_constant = _function(mutate(SOURCE, by_site[(2, "constant")]))
    assert module_constant["LIMIT"] == 4


def test_a_mutant_differs_from_the_original_in_one_place_only():
    unparsed = ast.unparse(ast.parse(SOURCE)).splitlines()
    for mutant in generate("example", SOURCE):
        lines = mutate(SOURCE, mutant.index).splitlines()
        if mutant.operator == "delete":
            continue  # a deleted raise leaves a `pass`: same line count, checked below
        assert len(lines) == len(unparsed)
        assert sum(a != b for a, b in zip(lines, unparsed, strict=True)) == 1, mutant
    deleted = mutate(SOURCE, next(m.index for m in generate("example", SOURCE)
                                  if m.operator == "delete"))
    assert "raise" not in deleted and "pass" in deleted


def test_every_core_module_yields_mutants_of_several_kinds_and_each_compiles():
    for name, (path, tests) in MODULES.items():
        source = (ROOT / path).read_text()
        mutants = generate(name, source, FUNCTIONS.get(name))
        kinds = Counter(m.operator for m in mutants)
        assert len(kinds) >= 4, (name, kinds)
        assert all((ROOT / test).is_file() for test in tests), name
        for mutant in mutants[:: max(1, len(mutants) // 5)]:
            compile(mutate(source, mutant.index, FUNCTIONS.get(name)), path, "exec")


def test_operators_are_documented():
    kinds = {m.operator for name, (path, _tests) in MODULES.items()
             for m in generate(name, (ROOT / path).read_text())}
    assert kinds <= set(mutation_test.OPERATORS)


TWO_FUNCTIONS = '''LIMIT = 3
STEP = 2


def f(a):
    return a + STEP


def g(a):
    def inner():
        return a * LIMIT
    return inner
'''
# with functions={"g"}: g's statements in order: first the nested inner (its return -> None,
# binop *), then `return inner` -> None; then LIMIT (read by inner); f and STEP are left alone


def test_a_module_restricted_to_functions_is_mutated_only_there():
    everything = generate("two", TWO_FUNCTIONS)
    only_g = generate("two", TWO_FUNCTIONS, frozenset({"g"}))
    assert [(m.line, m.operator) for m in only_g] == [(11, "return"), (11, "binop"),
                                                      (12, "return"), (1, "constant")]
    assert len(everything) == len(only_g) + 3  # f's return and binop, STEP
    binop = next(m for m in only_g if m.operator == "binop")
    namespace: dict = {}
    exec(compile(mutate(TWO_FUNCTIONS, binop.index, frozenset({"g"})), "<mutant>", "exec"),
         namespace)
    assert namespace["g"](6)() == 2.0 and namespace["f"](1) == 3  # 6 / 3; f untouched


def test_a_pooled_sample_is_seeded_and_leaves_out_the_excluded():
    modules = ["timing", "stream_monitor", "cdr"]
    first = select(modules, 0, seed=5, sample=12)
    assert first == select(modules, 0, seed=5, sample=12)  # reproducible
    drawn = [m for mutants in first.values() for m in mutants]
    assert len(drawn) == 12 and set(first) <= set(modules)
    assert all(mutants == sorted(mutants, key=lambda m: m.index) for mutants in first.values())
    again = select(modules, 0, seed=5, sample=12,
                   exclude=frozenset(mutant_key(m) for m in drawn))
    redrawn = [m for mutants in again.values() for m in mutants]
    assert len(redrawn) == 12 and not {mutant_key(m) for m in redrawn} & \
        {mutant_key(m) for m in drawn}
    per_module = select(["timing", "cdr"], 3, seed=5)
    assert [len(v) for v in per_module.values()] == [3, 3]
