"""The passes that advance a system one base step or many: general (any coupling and rate),
single-rate, discard retries, per-step time limit, and the compiled pass with its C source."""
