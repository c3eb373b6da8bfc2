"""arm3dof: model a robot arm from its URDF, control it, tune it, and see it."""
__version__ = "0.1.0"
