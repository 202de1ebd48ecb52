"""Co-simulation side of hopper-cosim: reference, metrics, results and the command line.

The master (later) works from FMU model descriptions only; the monolithic reference and the
metrics are analysis and may use the physics packages.
"""
