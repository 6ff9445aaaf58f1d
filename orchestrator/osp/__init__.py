"""The system for other tools: `mtaps export-osp` (OspSystemStructure.xml, the SSP .ssd) and
`mtaps run-osp` (an exported folder in libcosim). Imports the core, run.py, scenario/ and
views/, never another capability."""
