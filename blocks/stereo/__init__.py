"""Stereo geometry: disparity localization."""
