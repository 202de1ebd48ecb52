"""pythonfmu adapters of the plant, ground and controller, and the FMU build."""
