"""What the builds and the runs share below both: files written whole or not at all, the C
compiler, and the per-user cache folder.

It imports nothing of the project, so :mod:`fmus.packaging` (the FMU builds) and :mod:`cosim`
(the master's compiled pass, the native host check) can both stand on it without the engine
importing the FMU build.
"""
