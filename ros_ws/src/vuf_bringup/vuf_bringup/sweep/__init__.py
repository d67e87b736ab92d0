"""Sweeps, robustness maps and tuning on a Dask cluster (`vuf sweep`, `vuf map`, `vuf tune`).

grid    --grid values and scenario lists -> resolved runs, each named by a hash
store   one JSON record per finished run under the sweep's output directory (resume)
task    what a worker does with one run (the only code that runs on the cluster)
engine  serial, LocalCluster or a remote scheduler; progress, retries, failures
tables  sweep.csv, sweep.json and sweep.md from the records
maps    heatmaps over two grid keys, strategies side by side
tune    Optuna studies whose trials are sweeps of the same engine
"""
