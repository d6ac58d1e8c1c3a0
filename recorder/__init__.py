"""legid's PyBullet recorder: simulate a legged robot and write a ROS 2 MCAP log with truth."""

__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    """``recorder.record``, ``recorder.simulate``: lazy, so ``import recorder`` skips pybullet."""
    if name in ("record", "simulate", "ScenarioConfig"):
        from recorder import scenarios

        return getattr(scenarios, name)
    raise AttributeError(f"module 'recorder' has no attribute {name!r}")
