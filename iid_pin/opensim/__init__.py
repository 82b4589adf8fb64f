"""OpenSim models: .osim reading, import to URDF, export maps, OpenSim oracles."""
