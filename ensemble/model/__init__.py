"""The rotor: rotor files, FE elements and assembly, damping, modes, harmonic response,
reduction, and the names of its output channels."""
