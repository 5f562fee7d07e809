"""Moved to liesvf.field.spline_flow; kept so existing imports work."""
from .field.spline_flow import BETA_FACTOR_SLOPE, SplineCouplingFlow, _sigma_max_2x2, spline_certificate

__all__ = ["SplineCouplingFlow", "spline_certificate", "BETA_FACTOR_SLOPE"]
