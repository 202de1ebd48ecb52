"""The pythonfmu adapters: FMI glue around the physics packages, holding no equations (each travels inside its FMU)."""
