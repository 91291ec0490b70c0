"""`recorder_node` (skeleton: filled in by a later issue)."""

from __future__ import annotations

import sys

from quad_mpc.nodes.common import QuadNode, main_for


class Skeleton(QuadNode):
    def __init__(self) -> None:
        super().__init__("recorder_node")
        self.get_logger().info("recorder_node started (skeleton)")


def main(args=None) -> int:
    return main_for(Skeleton, args)


if __name__ == "__main__":
    sys.exit(main())
