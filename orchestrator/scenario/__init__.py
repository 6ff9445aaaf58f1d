"""Scenario reading: a scenario TOML (and the raos.csv it names) -> a checked Scenario, every
problem at once with file and key. Imports the core (system, master, sensors, metrics,
fmu_archive, problems, signals), never run.py or a capability above it."""
