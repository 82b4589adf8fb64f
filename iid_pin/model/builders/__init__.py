"""Builders of our URDF models from OpenSim models (offline: scripts/build_models.py); not used by solves."""
