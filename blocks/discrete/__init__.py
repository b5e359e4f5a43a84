"""Discrete-time math, delays and signal routing."""
