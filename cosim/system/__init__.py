"""Holding the system: specs and TOML files, SSP 1.0, the shipped systems and presets, and the wiring checks."""
