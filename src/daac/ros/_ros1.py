"""Import rospy and the message packages, wherever Debian or a ROS install put them.

Debian's ``ros-core`` puts rospy in /usr/lib/python3/dist-packages, which a
virtualenv does not see; it is appended (never prepended, so the venv's numpy
and friends win) when rospy is not importable otherwise.
"""

from __future__ import annotations

import sys
from pathlib import Path
from types import ModuleType

from daac.errors import DaacInputError

DEBIAN_DIST = Path("/usr/lib/python3/dist-packages")


def import_rospy() -> ModuleType:
    """The rospy module; a clear error if ROS 1 is not installed."""
    try:
        import rospy
    except ImportError:
        if DEBIAN_DIST.is_dir() and str(DEBIAN_DIST) not in sys.path:
            sys.path.append(str(DEBIAN_DIST))
        try:
            import rospy
        except ImportError:
            raise DaacInputError(
                "rospy is not importable",
                expected="ROS 1 (Debian: apt-get install ros-core python3-rospy "
                "python3-sensor-msgs python3-geometry-msgs python3-nav-msgs)",
            ) from None
    return rospy


def ros1_available() -> bool:
    """True if rospy and the message packages import (tests skip otherwise)."""
    try:
        import_rospy()
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
    except (DaacInputError, ImportError):
        return False
    return True
