"""OpenSim Moco as a peer (docs/opensim.md, Against Moco). In the opensim process (no casadi): squat_study
(Moco's predictive squat-to-stand), run (solve it, or score a trajectory by its goal), muscle_oracle
(OpenSim's muscle forces and moment arms). In ours: moments (ours against the oracle's), our_paths (an .osim
with our muscle paths)."""
