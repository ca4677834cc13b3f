"""The plan of the tables' GPU work and its runner: items whose progress is read from the
records (`items`), run on this machine, in a time-limited job or as submitit jobs
(`runner`, with `experiments.executors`); the kept policies' manifest (`artifacts`)."""
