"""Moved to liesvf.field.speed_factor; kept so existing imports work."""
from .field.speed_factor import SpeedFactor, check_speed_range

__all__ = ["SpeedFactor", "check_speed_range"]
