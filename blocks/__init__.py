"""The servolink block library, one package per family (sources, discrete, control, ...).

The registry (runtime/api/registry.py) discovers every block class in these packages: a
new block is a new module in its family's folder, and a new family a new folder.
"""
