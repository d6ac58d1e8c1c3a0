"""legid's PyBullet recorder: simulate a legged robot and write a ROS 2 MCAP log with truth."""

__version__ = "0.1.0"
