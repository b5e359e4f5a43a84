import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class DiscreteStateSpace(Block):
    """Discrete state-space system (after Simulink's Discrete State-Space):

        y[k]   = C x[k] + D u[k]
        x[k+1] = A x[k] + B u[k],      x[0] = x0

    with n states, m inputs and p outputs: A is n x n, B n x m, C p x n, D p x m.
    Matrices are lists of rows: a column B for two states is [[1], [2]]; [0.5] is the
    1 x 1 matrix [[0.5]]. The state is the attribute `x` (a numpy array).

    The matrices may be tuned only with unchanged shapes, and a block whose D was all
    zero at start cannot gain a nonzero D (its feedthrough is fixed at start). Units are
    those of the modelled system (x0 in state units).

        plant: {type: DiscreteStateSpace, params: {A: [[0.5]], B: [[1]], C: [[0.5]]}}
    """

    inputs = (In("u", doc="input, a number or a vector of m numbers; direct feedthrough "
                         "only when D has a nonzero element"),)
    outputs = (Out("y", doc="output, a numpy array of p numbers (a float when p = 1)"),)
    states = ("x",)

    A = Param("matrix", tunable=True, doc="state matrix, n x n")
    B = Param("matrix", tunable=True, doc="input matrix, n x m")
    C = Param("matrix", tunable=True, doc="output matrix, p x n")
    D = Param("matrix", None, tunable=True, doc="feedthrough matrix, p x m (default zeros)")
    x0 = Param("numeric", 0.0, doc="initial state, a number (for every state) or n numbers")

    def check(self):
        A, B, C = self.A, self.B, self.C
        n = A.shape[0]
        if A.size == 0 or A.shape[0] != A.shape[1]:
            raise self.error(f"A must be a nonempty square matrix, got {A.shape[0]} x "
                             f"{A.shape[1]}", param="A", hint="one row per state, "
                                                               "as many columns as rows")
        if B.shape[0] != n:
            raise self.error(f"B has {B.shape[0]} rows but there are {n} states (A is "
                             f"{n} x {n})", param="B",
                             hint="one row per state; a column is written [[1], [2]]")
        if C.shape[1] != n:
            raise self.error(f"C has {C.shape[1]} columns but there are {n} states",
                             param="C", hint="one column per state, one row per output")
        p, m = C.shape[0], B.shape[1]
        if self.D is not None and self.D.shape != (p, m):
            raise self.error(f"D is {self.D.shape[0]} x {self.D.shape[1]}, expected "
                             f"{p} x {m} (outputs x inputs)", param="D",
                             hint=f"one row per output ({p}), one column per input ({m})")
        if np.ndim(self.x0) and np.shape(self.x0) != (n,):
            raise self.error(f"x0 has {np.size(self.x0)} values, expected {n}", param="x0",
                             hint="a number for every state, or one value per state")

    def _direct(self):
        return self.D is not None and bool(np.any(self.D != 0))

    def feedthrough(self):
        return {"u": self._direct()}

    def _matrices(self):
        self._n, self._m = self.B.shape
        self._p = self.C.shape[0]
        self._Dm = self.D if self._direct() else None

    def start(self):
        self._matrices()
        self._ft = self._Dm is not None
        self.x = np.broadcast_to(np.asarray(self.x0, dtype=float), (self._n,)).copy()
        self._u = np.zeros(self._m)

    def params_changed(self, names):
        self.check()
        shapes = (self.B.shape[0], self.B.shape[1], self.C.shape[0])
        if shapes != (self._n, self._m, self._p):
            raise self.error("the number of states, inputs or outputs changed",
                             param=min(names & {"A", "B", "C", "D"} or {"A"}),
                             hint="dimensions are structural; restart to change them")
        if self._direct() and not self._ft:
            raise self.error("D became nonzero: the block would gain direct feedthrough",
                             param="D", hint="feedthrough is structural; restart to "
                                             "change it")
        self._matrices()

    def output(self, u):
        uv = np.asarray(u, dtype=float).reshape(-1)
        if uv.shape[0] != self._m:
            raise self.error(f"input u has {uv.shape[0]} elements, B expects {self._m}",
                             hint="give B one column per input element")
        self._u = uv
        y = self.C @ self.x
        if self._Dm is not None:
            y = y + self._Dm @ uv
        return float(y[0]) if self._p == 1 else y

    def update(self, u):
        self.x = self.A @ self.x + self.B @ self._u
