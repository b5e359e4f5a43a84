"""Sinks: consumers of signals (printing, logging, writing)."""
