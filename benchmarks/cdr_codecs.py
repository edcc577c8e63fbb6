"""Cost per call of the CDR codecs (pdsr_common.cdr) as the nodes call them, in microseconds.

Each call site of the lockstep path, in the form its node uses: the encode of ``PlantState``
(driver base), ``TorqueCommand`` and ``ControllerState`` (tsmc_node), ``SlopeState`` (slope
scheduler) and ``Clock`` (plant); the unpack of each received type alone, and ("decode")
followed by the reads of the fields its receiver uses (by name, or by position where the API
has no names). ``--baseline FILE`` loads another implementation of cdr.py (e.g.
``git show main:src/pdsr_common/pdsr_common/cdr.py > /tmp/cdr_main.py``) and times both call
by call site, back to back in alternating order, so that a pair sees one load: the result is
the median of the per-pair ratios (current / baseline). Its call sites are those of its API
(named ``encode`` when it has one, else positional ``pack``).

    python benchmarks/cdr_codecs.py [--repeats 15] [--calls 100000] [--baseline /tmp/cdr_main.py]
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, print_table, write_result

CALLS = 100_000
"""Calls timed per call site and repeat."""
STATE = (12, 345_000_000, "", 12_345, 0.01, -0.2, 0.05, 0.001, 0.0, 1.5, 0.3, 0.42, 0.7, 12_344)
"""A PlantState's values (declaration order, the header flattened)."""
INTERNALS = (12, 345_000_000, "", 12_345, "tsmc", 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8,
             0.9, 1.0, 1.1, 1.2, 1.3, False, 0.001, 0.02, True, 0, -1)
"""A ControllerState's values."""


def load(path: Path | None) -> ModuleType:
    """The cdr module of the workspace, or the one in ``path``."""
    if path is None:
        from pdsr_common import cdr

        return cdr
    spec = importlib.util.spec_from_file_location(f"cdr_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def call_sites(cdr: ModuleType) -> dict[str, Callable[[], object]]:
    """Name -> a no-argument call doing what the node does once."""
    ps, tc, ss, cs, ck = (cdr.PLANT_STATE, cdr.TORQUE_COMMAND, cdr.SLOPE_STATE,
                          cdr.CONTROLLER_STATE, cdr.CLOCK)
    state_data = ps.pack(*STATE)
    command_data = tc.pack(12, 345_000_000, "", 12_345, 0.5, 0.6)
    slope_data = ss.pack(12, 345_000_000, "", 0.05, 0.001, 0.0)
    clock_data = ck.pack(12, 345_000_000)
    sites: dict[str, Callable[[], object]] = {}
    if hasattr(ps, "encode"):
        names = dict(zip(ps.names, STATE, strict=True))
        internals = dict(zip(cs.names, INTERNALS, strict=True))
        sites["encode PlantState"] = lambda: ps.encode(
            sec=12, nanosec=345_000_000, frame_id="", seq=12_345, theta=0.01, theta_dot=-0.2,
            alpha=0.05, alpha_dot=0.001, alpha_ddot=0.0, phi=1.5, phi_dot=0.3, x=0.42,
            applied_torque=0.7, applied_state_seq=12_344)
        sites["encode TorqueCommand"] = lambda: tc.encode(
            sec=12, nanosec=345_000_000, frame_id="", state_seq=12_345, torque=0.5,
            torque_unsaturated=0.6)
        sites["encode ControllerState"] = lambda: cs.encode(
            sec=12, nanosec=345_000_000, frame_id="", state_seq=12_345, controller="tsmc",
            equilibrium=0.0, reference=0.1, reference_dot=0.2, reference_ddot=0.3, error=0.4,
            error_dot=0.5, s1=0.6, s2=0.7, observer_z=0.8, observer_s=0.9,
            disturbance_estimate=1.0, drift=1.1, input_gain=1.2, virtual_control=1.3,
            observer_reset=False, sample_period=0.001, disturbance_prediction=0.02,
            disturbance_prediction_valid=True, compensated_delay=0, measured_delay=-1)
        assert cs.encode(**internals) == cs.pack(*INTERNALS)
        sites["encode SlopeState"] = lambda: ss.encode(
            sec=12, nanosec=345_000_000, frame_id="", alpha=0.05, alpha_dot=0.001,
            alpha_ddot=0.0)
        sites["encode Clock"] = lambda: ck.encode(sec=12, nanosec=345_000_000)
        assert ps.encode(**names) == state_data

        def decode_state() -> object:
            s = ps.unpack(state_data)
            return (s.sec, s.nanosec, s.seq, s.theta, s.theta_dot, s.alpha, s.alpha_dot,
                    s.alpha_ddot, s.phi, s.phi_dot, s.applied_torque, s.applied_state_seq)

        def decode_command() -> object:
            c = tc.unpack(command_data)
            return c.state_seq, c.torque

        def decode_slope() -> object:
            s = ss.unpack(slope_data)
            return s.sec, s.nanosec, s.alpha, s.alpha_dot, s.alpha_ddot

        def decode_clock() -> object:
            c = ck.unpack(clock_data)
            return c.sec, c.nanosec
    else:
        sites["encode PlantState"] = lambda: ps.pack(
            12, 345_000_000, "", 12_345, 0.01, -0.2, 0.05, 0.001, 0.0, 1.5, 0.3, 0.42, 0.7,
            12_344)
        sites["encode TorqueCommand"] = lambda: tc.pack(12, 345_000_000, "", 12_345, 0.5, 0.6)
        sites["encode ControllerState"] = lambda: cs.pack(*INTERNALS)
        sites["encode SlopeState"] = lambda: ss.pack(12, 345_000_000, "", 0.05, 0.001, 0.0)
        sites["encode Clock"] = lambda: ck.pack(12, 345_000_000)

        def decode_state() -> object:
            (sec, nanosec, _frame_id, seq, theta, theta_dot, alpha, alpha_dot, alpha_ddot, phi,
             phi_dot, _x, applied_torque, applied_state_seq) = ps.unpack(state_data)
            return (sec, nanosec, seq, theta, theta_dot, alpha, alpha_dot, alpha_ddot, phi,
                    phi_dot, applied_torque, applied_state_seq)

        def decode_command() -> object:
            _sec, _nanosec, _frame_id, state_seq, torque, _unsaturated = tc.unpack(command_data)
            return state_seq, torque

        def decode_slope() -> object:
            sec, nanosec, _frame_id, alpha, alpha_dot, alpha_ddot = ss.unpack(slope_data)
            return sec, nanosec, alpha, alpha_dot, alpha_ddot

        def decode_clock() -> object:
            values = ck.unpack(clock_data)
            return values[0], values[1]
    sites.update({"unpack PlantState": lambda: ps.unpack(state_data),
                  "unpack TorqueCommand": lambda: tc.unpack(command_data),
                  "unpack SlopeState": lambda: ss.unpack(slope_data),
                  "unpack Clock": lambda: ck.unpack(clock_data),
                  "decode PlantState": decode_state, "decode TorqueCommand": decode_command,
                  "decode SlopeState": decode_slope, "decode Clock": decode_clock})
    return sites


def per_call_us(call: Callable[[], object], calls: int) -> float:
    """Wall time of one call [us], the loop's own cost included (the same for every site)."""
    started = time.perf_counter()
    for _ in range(calls):
        call()
    return (time.perf_counter() - started) / calls * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--calls", type=int, default=CALLS)
    parser.add_argument("--baseline", type=Path, default=None,
                        help="another cdr.py to time alongside (paired, alternating order)")
    args = parser.parse_args()
    variants = {"current": call_sites(load(None))}
    if args.baseline is not None:
        variants["baseline"] = call_sites(load(args.baseline))
    names = list(variants)
    times: dict[str, dict[str, list[float]]] = {
        name: {site: [] for site in sites} for name, sites in variants.items()}
    for repeat in range(args.repeats):
        for site in variants["current"]:
            # current and baseline back to back, in alternating order: a pair sees one load
            for name in names if repeat % 2 == 0 else names[::-1]:
                times[name][site].append(per_call_us(variants[name][site], args.calls))
    medians = {name: {site: median(values) for site, values in by_site.items()}
               for name, by_site in times.items()}
    ratios = {site: median([c / b for c, b in zip(times["current"][site],
                                                  times["baseline"][site], strict=True)])
              for site in times["current"]} if "baseline" in times else {}
    rows = []
    for site, current in medians["current"].items():
        text = f"{current:.2f} us"
        if ratios:
            text += (f", baseline {medians['baseline'][site]:.2f} us; paired ratio "
                     f"{ratios[site]:.2f}")
        rows.append((site, text, "ratio <= 1.10" if ratios else "-"))
    step = {name: sum(by_site[site] for site in by_site if not site.startswith("unpack"))
            for name, by_site in medians.items()}
    text = f"{step['current']:.2f} us"
    if ratios:
        text += f", baseline {step['baseline']:.2f} us: {step['current'] / step['baseline']:.2f}"
    rows.append(("a lockstep step (5 encodes, 4 decodes)", text, "-"))
    print_table(f"CDR codecs per call (median of {args.repeats} x {args.calls})", rows)
    write_result("codecs", {"repeats": args.repeats, "calls": args.calls,
                            "baseline": str(args.baseline or ""), "median_us": medians,
                            "median_paired_ratio": ratios, "step_us": step})
    return 0


if __name__ == "__main__":
    sys.exit(main())
