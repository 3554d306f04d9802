"""rotor-ensemble: ensemble simulation of a rubbing rotor with a loosened pedestal.

SI units throughout the physics; r/min, um and g m appear only at the edges
(rotor files, command line, tables), always named as such.
"""

__version__ = "0.1.0"
