"""Republish one LaserScan topic on another (a scan publisher the watchdog test can kill)."""

from __future__ import annotations

import sys

from daac.ros._ros1 import import_rospy


def main() -> None:
    rospy = import_rospy()
    from sensor_msgs.msg import LaserScan

    src, dst = sys.argv[1], sys.argv[2]
    rospy.init_node("daac_test_relay", anonymous=True)
    pub = rospy.Publisher(dst, LaserScan, queue_size=1)
    rospy.Subscriber(src, LaserScan, pub.publish, queue_size=1)
    rospy.spin()


if __name__ == "__main__":
    main()
