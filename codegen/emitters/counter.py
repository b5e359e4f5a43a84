from ..emitter import Emitter, c_double


def _rising(prev, cur):
    return f"(({prev} < 0.0 && 0.0 <= {cur}) || ({prev} == 0.0 && 0.0 < {cur}))"


def _falling(prev, cur):
    return f"(({prev} > 0.0 && 0.0 >= {cur}) || ({prev} == 0.0 && 0.0 > {cur}))"


def _event(kind, prev, cur):
    if kind in ("level", "nonzero"):
        return f"({cur} != 0.0)"
    if kind == "rising":
        return _rising(prev, cur)
    if kind == "falling":
        return _falling(prev, cur)
    return f"({_rising(prev, cur)} || {_falling(prev, cur)})"


class CounterEmitter(Emitter):
    """Counter Limited / Free-Running / DSP Counter, every variant, mode, reset_on and
    count_on. Counts are integers held exactly in doubles (up to 2**32 - 1); limit and
    hit_value are tunable, initial fixed, the limit input read every tick when
    connected."""


    def parameters(self):
        params = [self.param("initial"), self.param("hit_value")]
        # the limit parameter acts in mode limited while the limit input is unconnected
        if self.block.mode != "free_running" and "limit" not in self.block.connected:
            params.insert(0, self.param("limit"))
        return params

    def out_widths(self, in_widths):
        for name, w in zip(("limit", "reset", "event"), in_widths):
            if w != 1:
                raise self.unsupported(f"{name} width", w, "scalar inputs")
        return [1, 1, 1]

    def states(self):
        return [self.var("s"), self.var("wrapped"), self.var("prev_reset"),
                self.var("prev_event")]

    def start(self):
        return [f"{self.var_ref('s')} = {self.param_ref('initial')};",
                f"{self.var_ref('wrapped')} = 0.0;",
                f"{self.var_ref('prev_reset')} = 0.0;", f"{self.var_ref('prev_event')} = 0.0;"]

    # -- L, R, E of this tick, as locals -------------------------------------------------
    def _events(self, ins):
        limit, reset, event = ins
        b = self.block
        if limit is not None:
            L = str(limit)
        elif b.mode == "free_running":
            L = c_double(float(2**b.bits - 1))
        else:
            L = self.param_ref("limit")
        R = "0" if reset is None else _event(b.reset_on, self.var_ref("prev_reset"), reset)
        E = "1" if b.count_on == "free_running" else \
            _event(b.count_on, self.var_ref("prev_event"), event)
        return [f"const double L = {L};", f"const int R = {R};", f"const int E = {E};",
                "(void)L; (void)R; (void)E;"]

    def _present(self):
        """Lines setting locals c and w (the present count and wrap flag)."""
        b, s = self.block, self.var_ref("s")
        wr, init = self.var_ref("wrapped"), self.param_ref("initial")
        if b.variant == "state":
            return [f"double c = {s}; double w = {wr};"]
        if b.variant == "reset_feedthrough":
            lines = [f"double c = R ? {init} : {s}; double w = R ? 0.0 : {wr};"]
            if b.count_on != "free_running":
                lines += ["if (E) { c = c + 1.0; if (c > L) { c = 0.0; w = 1.0; } "
                          "else { w = 0.0; } } else { w = 0.0; }"]
            return lines
        return ["double c, w;",
                f"if (R) {{ c = {init}; w = 0.0; }} else if ({s} > L) {{ c = 0.0; w = 1.0; }} "
                f"else {{ c = {s}; w = {wr}; }}"]

    def output(self, ins, outs):
        count, wrap, hit = outs
        body = self._events(ins) + self._present()
        body += [f"{count} = c;", f"{wrap} = w;",
                 f"{hit} = (c == {self.param_ref('hit_value')}) ? 1.0 : 0.0;"]
        return ["{"] + [f"    {line}" for line in body] + ["}"]

    def update(self, ins, outs):
        b, s = self.block, self.var_ref("s")
        wr, init = self.var_ref("wrapped"), self.param_ref("initial")
        inc = (f"{{ double x = {{X}} + 1.0; if (x > L) {{ {s} = 0.0; {wr} = 1.0; }} "
               f"else {{ {s} = x; {wr} = 0.0; }} }}")
        body = self._events(ins)
        if b.variant == "state":
            body += [f"if (R) {{ {s} = {init}; {wr} = 0.0; }}",
                     f"else if (E) {inc.replace('{X}', s)}",
                     f"else {{ {wr} = 0.0; }}"]
        else:
            body += self._present()
            if b.variant == "reset_feedthrough" and b.count_on != "free_running":
                body += [f"{s} = c; {wr} = 0.0; (void)w;"]
            else:
                body += [f"(void)w; if (E) {inc.replace('{X}', 'c')}",
                         f"else {{ {s} = c; {wr} = 0.0; }}"]
        _, reset, event = ins
        if reset is not None:
            body.append(f"{self.var_ref('prev_reset')} = {reset};")
        if event is not None:
            body.append(f"{self.var_ref('prev_event')} = {event};")
        return ["{"] + [f"    {line}" for line in body] + ["}"]
