"""Load a compiled model library with ctypes: the C model driven from Python, for
back-to-back tests and benchmarks (no FMI layer in between)."""
from __future__ import annotations

import ctypes

from servolink.runtime.api.errors import GraphError

from .model_c import ModelCode


class NativeModel:
    """One instance of the generated C model in a ctypes buffer."""

    def __init__(self, code: ModelCode, library: str):
        self.code = code
        self.lib = ctypes.CDLL(library)
        n = code.name
        self._defaults = getattr(self.lib, f"{n}_defaults")
        self._initialize = getattr(self.lib, f"{n}_initialize")
        self._step = getattr(self.lib, f"{n}_step")
        self._set = getattr(self.lib, f"{n}_set")
        self._set.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_double]
        self._get = getattr(self.lib, f"{n}_get")
        self._get.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.POINTER(ctypes.c_double)]
        size = getattr(self.lib, f"{n}_sizeof")
        size.restype = ctypes.c_ulong
        self.buffer = ctypes.create_string_buffer(size())
        self.ptr = ctypes.cast(self.buffer, ctypes.c_void_p)
        self.vr = {v.name: v.vr for v in code.variables}
        self._defaults(self.ptr)

    def initialize(self) -> None:
        self._initialize(self.ptr)

    def set(self, name: str, value: float) -> None:
        if self._set(self.ptr, self.vr[name], float(value)) != 0:
            raise GraphError(f"cannot set '{name}'")

    def get(self, name: str) -> float:
        out = ctypes.c_double()
        if self._get(self.ptr, self.vr[name], ctypes.byref(out)) != 0:
            raise GraphError(f"cannot read '{name}'")
        return out.value

    def step(self) -> None:
        self._step(self.ptr)
