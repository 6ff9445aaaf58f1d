"""`mtaps operability`: the study over sea states (spec, runs on sweep's Dask engine, statistics,
tables, the diagram). Imports the core, sweep.py and scenario/, never another capability."""
