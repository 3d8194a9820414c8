"""Arm models: the paper arm, URDF arms, uncertainty, model error; a Config for one arm."""
