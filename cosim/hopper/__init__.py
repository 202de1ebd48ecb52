"""The hopper's own vocabulary on top of the generic system model: the controllers and
scenarios the commands offer, the nominal hopper a plant's start values describe, the dating
of the predictive law's measurements, the system a command's words describe, and the one-FMU
container export.

:mod:`cosim.system` knows systems of any FMUs; this package knows this project's.
"""
