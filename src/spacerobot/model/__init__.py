"""The free-floating planar chain: its parameters (:class:`Robot`) and the compiled kernels of its dynamics."""

from .robot import Robot

__all__ = ["Robot"]
