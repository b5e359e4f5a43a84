"""Functional Mock-up Units: co-simulation FMUs (FMI 2.0 and 3.0) run inside a graph."""
