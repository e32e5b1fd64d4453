"""The paper's experiments: runs of a sweep, the sweep on Ray Tune, Table 1 and the Pareto front."""
