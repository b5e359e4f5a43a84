"""The servolink engine, in layers; each imports only the layers below it.

- `api`: what a block is written against (Block, ports, Param, errors, sample times,
  the registry that discovers blocks, a harness to test one block).
- `build`: from YAML to a compiled Model (document, graph, workspace, flatten, rates,
  compiler, target profiles).
- `run`: executing a Model (scheduler, multi-tasking, pacing, recording, signal logs).
- `tuning`: live tuning (External Mode) over HTTP.
- `app`: the command line and what only it needs (service units, drawing, reports, the
  block reference); the one layer that imports blocks and codegen.

tests/unit/test_layers.py reads the imports and fails when a layer reaches upward.
"""
