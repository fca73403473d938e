"""tirbc: red blood cells in plasma, a Kelvin-Voigt particle network in a D2Q9 lattice-Boltzmann fluid.

Importing tirbc does not start Taichi; call :func:`tirbc.runtime.init` first.
"""

__version__ = "0.1.0"
