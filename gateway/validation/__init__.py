"""The parts of `mtaps validate` (gateway.validate is the entry point), one job a module:

- signals: the names of the controller's sensed signals;
- rigfile: the rig file (what the FMU must show, and why) read and checked into a Rig;
- results: the check names in report order, CheckResult construction, the Validation found;
- static_checks: checks of the FMU file itself (FMI validation, interface, exports, sources);
- closed_loop: the simulation runs on the rig model and the closed-loop, robustness and
  determinism checks on them;
- timing: the FMU stepped alone, timed, and its commands checked against the bands;
- report: report.md, report.json, the progress lines and the figures.

Split so each part can be read, tested and changed on its own.
"""
