"""Write an offline run as a bag in the layout of a recorded lockstep run (``pdsr_offline --bag``).

Topics, types, stamps and ``seq`` are those of the node graph: ``/plant_state``,
``/slope_state``, ``/torque_command`` and ``/controller_state`` (and ``/plant_truth`` with the
sensor model on, as plant_node publishes it), stamped with the simulation
time of the step (``step_stamp_ns``), log time = that stamp. The layered parameters go into the
bag's custom data ``pdsr_bag.parameters`` as the recorder stores them, so ``pdsr_plot`` and
``bag_player`` treat the bag like a recorded one. ROS-free: messages are built and serialized
with ``rosbags``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pdsr_control.controller_base import ControlOutput
from pdsr_driver.timing import NANOSECONDS, step_stamp_ns
from pdsr_sim.simulator import PlantSample
from pdsr_sim.slope_profiles import SlopeSample

TOPICS = {
    "/plant_state": "pdsr_msgs/msg/PlantState",
    "/plant_truth": "pdsr_msgs/msg/PlantState",
    "/slope_state": "pdsr_msgs/msg/SlopeState",
    "/torque_command": "pdsr_msgs/msg/TorqueCommand",
    "/controller_state": "pdsr_msgs/msg/ControllerState",
}


class OfflineBag:
    """A rosbag2 (MCAP) bag that an offline run writes sample by sample; a context manager."""

    def __init__(self, path: Path, parameters: dict[str, Any], control_rate_hz: float,
                 truth: bool = False) -> None:
        """``truth``: also write ``/plant_truth`` (the sensor model is on)."""
        from pdsr_bag.bag_io import BagWriter, make_qos

        self._rate = control_rate_hz
        self._writer = BagWriter(path)
        self._writer.open()  # BagError if the path exists
        self._writer.set_custom_data("pdsr_bag.parameters", json.dumps(parameters))
        self._types = self._writer.typestore.types
        self._serialize = self._writer.typestore.serialize_cdr
        self._connections = {
            topic: self._writer.add_topic(topic, msgtype, [make_qos()])
            for topic, msgtype in TOPICS.items() if truth or topic != "/plant_truth"
        }

    def _header(self, stamp_ns: int) -> Any:
        sec, nanosec = divmod(stamp_ns, NANOSECONDS)
        return self._types["std_msgs/msg/Header"](
            stamp=self._types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
            frame_id="",
        )

    def _write(self, topic: str, stamp_ns: int, message: Any) -> None:
        data = self._serialize(message, TOPICS[topic])
        self._writer.write(self._connections[topic], stamp_ns, bytes(data))

    def write_step(
        self,
        sample: PlantSample,
        slope: SlopeSample,
        out: ControlOutput,
        controller: str,
        truth: PlantSample | None = None,
    ) -> None:
        """One step as the graph publishes it: the slope, the state (``sample``: what the
        sensors report), the true state (``truth``, when the bag has ``/plant_truth``), the
        command answering it and the controller's internals (the state at the horizon is
        answered too)."""
        stamp_ns = step_stamp_ns(sample.seq, self._rate)
        header = self._header(stamp_ns)
        types = self._types
        self._write("/slope_state", stamp_ns, types[TOPICS["/slope_state"]](
            header=header, alpha=slope.alpha, alpha_dot=slope.alpha_dot,
            alpha_ddot=slope.alpha_ddot))
        for topic, state in (("/plant_state", sample), ("/plant_truth", truth)):
            if state is None:
                continue
            self._write(topic, stamp_ns, types[TOPICS[topic]](
                header=header, seq=state.seq, theta=state.theta, theta_dot=state.theta_dot,
                alpha=state.alpha, alpha_dot=state.alpha_dot, alpha_ddot=state.alpha_ddot,
                phi=state.phi, phi_dot=state.phi_dot, x=state.x,
                applied_torque=state.applied_torque,
                applied_state_seq=state.applied_state_seq))
        self._write("/torque_command", stamp_ns, types[TOPICS["/torque_command"]](
            header=header, state_seq=sample.seq, torque=out.torque,
            torque_unsaturated=out.torque_unsaturated))
        self._write("/controller_state", stamp_ns, types[TOPICS["/controller_state"]](
            header=header, state_seq=sample.seq, controller=controller,
            equilibrium=out.equilibrium, reference=out.reference,
            reference_dot=out.reference_dot, reference_ddot=out.reference_ddot,
            error=out.error, error_dot=out.error_dot, s1=out.s1, s2=out.s2,
            observer_z=out.observer_z, observer_s=out.observer_s,
            disturbance_estimate=out.disturbance_estimate, drift=out.drift,
            input_gain=out.input_gain, virtual_control=out.virtual_control,
            observer_reset=out.observer_reset, sample_period=out.sample_period,
            disturbance_prediction=out.disturbance_prediction,
            disturbance_prediction_valid=out.disturbance_prediction_valid,
            compensated_delay=out.compensated_delay, measured_delay=out.measured_delay))

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> OfflineBag:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
