"""OpenSim Moco as a peer: Moco's predictive squat-to-stand, built and solved through ``opensim`` (its own process)."""
