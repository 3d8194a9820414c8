"""Arm models: the paper arm, URDF arms, uncertainty, model error, a Config's arm."""
