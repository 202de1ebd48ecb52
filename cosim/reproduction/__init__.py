"""The thesis reproduction: the six runs through the FMUs and the reference, the report and the figures."""
