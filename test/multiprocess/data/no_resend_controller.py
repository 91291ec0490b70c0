"""A deliberately broken lockstep controller (test data for ``lockstep-check``): it speaks the
protocol through :class:`quad_mpc.lockstep.ControllerSide` and answers every new measurement
with hover thrust, but never answers a re-sent measurement. Everything else conforms: the
handshake, the token and numbering, foreign traffic, the safe stop, the version rule."""

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from quad_msgs.msg import ControlInput, Measurement
from std_msgs.msg import String

from quad_mpc.frames import SAFE_STOP_FRAME
from quad_mpc.lockstep import ControllerSide
from quad_mpc.ros import conversions as cv
from quad_mpc.ros.dds import configure_dds
from quad_mpc.ros.qos import DATA, LATCHED
from quad_mpc.topics import NAMESPACE, NAMES
from quad_sim.params import VehicleParams

TS = 0.02


class NoResendController(Node):
    def __init__(self) -> None:
        super().__init__("no_resend_controller", namespace=NAMESPACE)
        self.side = ControllerSide(TS)
        self.hover = [VehicleParams().hover_thrust, 0.0, 0.0, 0.0]
        self.last = None
        self.pub_ready = self.create_publisher(String, NAMES["controller"], LATCHED)
        self.pub_u = self.create_publisher(ControlInput, NAMES["control"], DATA)
        self.create_subscription(Measurement, NAMES["measurement"], self.on_measurement, DATA,
                                 raw=True)
        self.create_subscription(String, NAMES["run_config"], self.on_run_config, LATCHED)
        self.create_timer(0.05, self.confirm)
        self.refused = False

    def on_run_config(self, msg: String) -> None:
        decision = self.side.on_announcement(msg.data)
        if decision.kind == "refused":
            self.get_logger().error(decision.message)
            self.refused = True
        self.confirm()

    def confirm(self) -> None:
        c = self.side.confirmation(self.get_fully_qualified_name(), True,
                                   self.pub_u.get_subscription_count())
        if c is not None:
            self.pub_ready.publish(String(data=c.to_json()))

    def on_measurement(self, data: bytes) -> None:
        m = cv.measurement_from_cdr(data)
        if self.side.screen_input(m.run_token, m.stamp_ns, m.sequence).kind != "take":
            return   # the defect: a re-sent measurement ("resent") is not answered again
        self.publish(m.stamp_ns, "base_frd")

    def publish(self, stamp: int, frame_id: str) -> None:
        token, sequence = self.side.next_command(stamp)
        self.last = stamp
        self.pub_u.publish(cv.control_to_cdr(self.hover, stamp, stamp + 20_000_000, token,
                                             sequence, frame_id))


def main() -> int:
    configure_dds()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = NoResendController()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    try:
        while not stop and not node.refused:
            executor.spin_once(timeout_sec=0.05)
        if stop:
            node.publish(node.last + 20_000_000 if node.last is not None else 0,
                         SAFE_STOP_FRAME)
            node.pub_u.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
    except ExternalShutdownException:
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 2 if node.refused else 0


if __name__ == "__main__":
    sys.exit(main())
