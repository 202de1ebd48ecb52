"""The passes that advance a run, under one contract (:mod:`cosim.engine.stepping.state`):
the general Python pass (any coupling and rate, a per-step time limit), the hoisted single-rate
pass, discard retries, and the compiled pass with its C source; :mod:`.selection` picks one."""
