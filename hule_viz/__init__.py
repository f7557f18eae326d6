"""hule_viz: subsystem-based adaptive impedance control of a 7-DoF haptic exoskeleton, made visible.

Implements Hejrati & Mattila, "Nonlinear Subsystem-based Adaptive Impedance Control of Physical
Human-Robot-Environment Interaction in Contact-rich Tasks", IEEE RA-L 2023.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
