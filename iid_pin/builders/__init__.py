"""The bundled human models, built as URDF from published parameters."""
