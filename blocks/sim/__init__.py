"""Simulated hardware: the synthetic stereo rig and plant models."""
