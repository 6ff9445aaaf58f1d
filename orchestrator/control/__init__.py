"""Controller analysis: `mtaps bound` (the best any controller can do inside the bands, an LP)
and `mtaps design-controller` (the positioner's design). Imports the core, run.py and
scenario/, never another capability."""
