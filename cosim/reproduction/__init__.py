"""The thesis reproduction: the runs of every controller through the FMUs and the reference, the report and the figures."""
