"""Running a system: the master (life cycle, clock, get/set), its stepping passes and the result table."""
