"""C emitters: gain.py here is the emitter of blocks/<family>/gain.py (codegen/emitter.py,
emitter_for, finds them by that convention); c_math.py holds the C mirrors of Python's
and numpy's min/max/clip that they share."""
