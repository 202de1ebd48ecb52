"""Holding the system: specs and TOML files, SSP 1.0, the shipped systems, overrides and the
``--set`` grammar, and the wiring checks. Nothing here knows the hopper (that is :mod:`cosim.hopper`)."""
