"""Bringup of the fpr flying parallel robot: parameters, launch, MAVLink bridge, demo."""
