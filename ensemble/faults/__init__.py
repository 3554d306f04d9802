"""The fault laws: the rotor-stator rub and the loosened pedestal, one module each (the NumPy
laws and their Taichi twins)."""
