"""Moved to liesvf.field.model (StableVectorField; its parts in field.euler_flow, field.latent, field.file_format);
kept so existing imports work."""
from .field.euler_flow import SpectralLinear
from .field.file_format import FORMAT_NAME, FORMAT_VERSION, FORMAT_VERSION_SPEED, FORMAT_VERSION_SPLINE, atomic_write
from .field.model import FLOWS, ArrayLike, StableVectorField, _as_target
from .field.speed_factor import SpeedFactor
from .field.spline_flow import SplineCouplingFlow

__all__ = ["StableVectorField", "SpectralLinear", "FORMAT_NAME", "FORMAT_VERSION", "FORMAT_VERSION_SPLINE",
           "FORMAT_VERSION_SPEED", "FLOWS", "ArrayLike", "atomic_write", "SpeedFactor", "SplineCouplingFlow"]
