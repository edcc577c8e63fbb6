"""Config dataclasses as schemas: names, defaults, binding, range checks, one declaration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import pytest
from pdsr_common.parameter_schema import (
    POSITIVE,
    check_fields,
    from_parameters,
    group,
    parameter,
    shared,
    specs_of,
    to_parameters,
)
from pdsr_common.parameter_spec import ParameterSpec

RATE = ParameterSpec("rate_hz", 1000.0, "a run-wide rate", "Hz", min_value=0.0,
                     min_exclusive=True)


@dataclass(frozen=True)
class Wheel:
    PARAMETER_PREFIX: ClassVar[str] = "wheel."

    radius: float = parameter(0.1, "wheel radius", "m", **POSITIVE)
    spokes: int = parameter(12, "spoke count", min_value=3, max_value=64)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class Cart:
    PARAMETER_PREFIX: ClassVar[str] = "cart."

    front: Wheel = group(Wheel)
    rate_hz: float = shared(RATE)
    lambda_: float = parameter(2.0, "a gain under another name", name="cart.lambda",
                               read_only=False, **POSITIVE)
    kind: str = parameter("push", "kind", choices=("push", "pull"))

    def __post_init__(self) -> None:
        check_fields(self)


def test_names_defaults_and_order_come_from_the_fields():
    specs = specs_of(Cart)
    assert [s.name for s in specs] == ["wheel.radius", "wheel.spokes", "rate_hz", "cart.lambda",
                                       "cart.kind"]
    assert [s.default for s in specs] == [0.1, 12, 1000.0, 2.0, "push"]
    by_name = {s.name: s for s in specs}
    assert by_name["rate_hz"] is RATE  # shared: the one definition, not a copy
    assert by_name["cart.lambda"].read_only is False and by_name["cart.kind"].read_only is True
    assert by_name["wheel.spokes"].range_text() == "[3, 64]"
    assert by_name["wheel.radius"].range_text() == "(0.0, inf]"


def test_from_parameters_binds_flat_names_and_round_trips():
    cart = from_parameters(Cart, {"wheel.spokes": 8.0, "cart.lambda": 3, "rate_hz": 500})
    assert cart.front.spokes == 8 and isinstance(cart.front.spokes, int)
    assert cart.lambda_ == 3.0 and isinstance(cart.lambda_, float)
    assert cart.rate_hz == 500.0 and cart.front.radius == 0.1
    assert to_parameters(cart) == {"wheel.radius": 0.1, "wheel.spokes": 8, "rate_hz": 500.0,
                                   "cart.lambda": 3.0, "cart.kind": "push"}
    assert from_parameters(Cart, to_parameters(cart)) == cart


@pytest.mark.parametrize("make,name", [
    (lambda: Wheel(radius=0.0), "wheel.radius"),        # (0, inf]: 0 itself is refused
    (lambda: Wheel(spokes=65), "wheel.spokes"),
    (lambda: Cart(kind="drag"), "cart.kind"),
    (lambda: Cart(rate_hz=-1.0), "rate_hz"),
    (lambda: from_parameters(Cart, {"cart.lambda": float("nan")}), "cart.lambda"),
])
def test_direct_construction_and_binding_check_the_ranges_of_the_schema(make, name):
    with pytest.raises(ValueError, match=f"'{name}'"):
        make()


def test_a_name_declared_twice_is_a_programming_error():
    @dataclass(frozen=True)
    class Twice:
        PARAMETER_PREFIX: ClassVar[str] = "t."
        a: float = parameter(1.0, "a")
        b: float = parameter(1.0, "b", name="t.a")

    with pytest.raises(TypeError, match=r"t\.a"):
        specs_of(Twice)
