"""Sub-commands of the ``rotor-ensemble`` command line, one module each."""
