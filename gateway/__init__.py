"""Rig side of mtaps: pre-deployment validation of a controller FMU, the Modbus TCP gateway
that runs that same FMU against the rig's PLC, and a virtual rig for hardware-in-the-loop tests
(design.md section 9)."""
