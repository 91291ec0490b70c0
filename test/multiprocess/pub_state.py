"""Child process for test_processes: publishes a known QuadState until killed."""

import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from quad_mpc.ros import conversions as cv
from quad_mpc.ros.dds import configure_dds
from quad_msgs.msg import QuadState

configure_dds()
rclpy.init()
node = rclpy.create_node("test_state_publisher")
pub = node.create_publisher(QuadState, "/quad/state",
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
x = [float(i) / 10 for i in range(12)]
try:
    for _ in range(600):
        pub.publish(cv.state_to_msg(x, 42))
        time.sleep(0.05)
except KeyboardInterrupt:
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
sys.exit(0)
