"""The one robot description (URDF) and loaders for MuJoCo and Pinocchio."""
