"""Measured data: reading tables (text, CSV, OpenSim .mot/.sto, C3D), the bundled references, and the force-plate
analysis of a jump. Below the problem files, which may weigh a subject on a reference."""
