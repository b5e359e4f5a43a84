"""C emitters, one module per block module: blocks/<family>/gain.py has gain.py here
(codegen/emitter.py: emitter_for finds them by that convention)."""
