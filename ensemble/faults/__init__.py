"""The fault laws: the rotor-stator rub and the loosened pedestal (NumPy; their Taichi
twins are in ``kernels``)."""
