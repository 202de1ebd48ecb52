"""Many runs: the executors (local processes or Dask), step-size sensitivity, parameter grids, gain and inertia sweeps."""
