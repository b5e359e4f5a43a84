"""Scheduler semantics: sample hits, rate transitions (docs/semantics.md ST-A, RT-A, RT-B),
phases, durations, logging and staged parameter changes."""
import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.sampletime import Rate, TickRate, base_tick, exact, in_ticks


def test_st_a_sample_hit_table():
    # Worked example ST-A: vision [0.1, 0], counter [1, 0], logger [1, 0.5].
    rates = [Rate(exact(0.1)), Rate(exact(1)), Rate(exact(1), exact(0.5))]
    tick = base_tick(rates)
    assert float(tick) == 0.1
    vision, counter, logger = (in_ticks(r, tick) for r in rates)
    assert (vision, counter, logger) == (TickRate(1, 0), TickRate(10, 0), TickRate(10, 5))
    hits = {k: (vision.hits(k), counter.hits(k), logger.hits(k)) for k in range(16)}
    assert hits[0] == (True, True, False)
    assert all(hits[k] == (True, False, False) for k in (1, 2, 3, 4, 6, 7, 8, 9))
    assert hits[5] == (True, False, True)
    assert hits[10] == (True, True, False)
    assert hits[15] == (True, False, True)


def test_base_tick_is_exact_for_decimal_periods():
    assert base_tick([Rate(exact(0.1)), Rate(exact(0.25))]) == exact(0.05)
    assert base_tick([Rate(exact(0.3)), Rate(exact(0.2))]) == exact(0.1)


RT_GRAPH = """
servolink: 1
name: rt
rate: 0.1
blocks:
  fast: {type: Clock}
  index: {type: Gain, params: {k: 10}}
  down: {type: RateTransition, rate: 1.0}
  slow: {type: Gain, params: {k: 2}}
  up: {type: RateTransition, rate: 0.1, params: {initial: -1}}
  out: {type: Gain}
links:
  - fast.y -> index.u
  - index.y -> down.in
  - down.out -> slow.u
  - slow.y -> up.in
  - up.out -> out.u
"""


def _run(path, steps, signals):
    sim = Simulator(compile_file(path), log=signals)
    sim.run(steps=steps)
    return {name: (t, [float(v) for v in values]) for name, (t, values) in sim.recorded().items()}


def test_rt_a_and_rt_b(write_graph):
    # RT-A: u(0.1k) = k sampled by a 10 Hz -> 1 Hz ZOH gives 0, 10, 20 at t = 0, 1, 2.
    # RT-B: the slow block doubles them (0, 20, 40); the 1 Hz -> 10 Hz 1/z with IC -1 gives
    # -1 on [0, 1), 0 on [1, 2), 20 on [2, 3), 40 from 3.
    log = _run(write_graph(RT_GRAPH), 31, ["down.out", "slow.y", "out.y"])
    t, down = log["down.out"]
    assert list(np.round(t, 9)) == [0.0, 1.0, 2.0, 3.0]
    assert [round(v, 9) for v in down] == [0.0, 10.0, 20.0, 30.0]
    assert [round(v, 9) for v in log["slow.y"][1]] == [0.0, 20.0, 40.0, 60.0]
    t, out = log["out.y"]
    assert len(t) == 31
    expected = [-1.0] * 10 + [0.0] * 10 + [20.0] * 10 + [40.0]
    assert [round(v, 9) for v in out] == expected


def test_check_names_transition_modes(write_graph):
    model = compile_file(write_graph(RT_GRAPH))
    modes = {cb.path: cb.transition_mode for cb in model.blocks if cb.transition_mode}
    assert modes == {"down": "ZOH", "up": "1/z"}
    # The 1/z block has no feedthrough, so it comes before everything it feeds.
    order = [cb.path for cb in model.blocks]
    assert order.index("up") < order.index("out")


def test_output_phase_then_update_phase(write_graph):
    # A chain of two UnitDelays fed by a clock: y2[k] = u[k-2]; if updates ran before the
    # second delay's output, it would see this tick's value.
    path = write_graph("""
        servolink: 1
        rate: 1
        blocks:
          t: {type: Clock}
          d1: {type: UnitDelay, params: {initial: -1}}
          d2: {type: UnitDelay, params: {initial: -2}}
        links: [t.y -> d1.u, d1.y -> d2.u]
    """)
    log = _run(path, 5, ["d1.y", "d2.y"])
    assert log["d1.y"][1] == [-1.0, 0.0, 1.0, 2.0, 3.0]
    assert log["d2.y"][1] == [-2.0, -1.0, 0.0, 1.0, 2.0]


def test_offset_rate_runs_only_on_its_hits(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 0.5
        blocks:
          t: {type: Clock, rate: [1, 0.5]}
        links: []
    """)
    t, values = _run(path, 7, ["t.y"])["t.y"]
    assert list(t) == [0.5, 1.5, 2.5]
    assert values == [0.5, 1.5, 2.5]


def test_duration_includes_end_time(write_graph):
    sim = Simulator(compile_file(write_graph(RT_GRAPH)))
    assert sim.steps_for(3.0) == 31
    assert sim.steps_for(0.05) == 1


def test_time_has_no_drift_over_a_long_run(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 0.1
        blocks: {t: {type: Clock}}
        links: []
    """)
    sim = Simulator(compile_file(path), log=["t.y"])
    sim.run(steps=100_001)
    times, values = sim.recorded()["t.y"]
    assert values[-1] == 10000.0  # 100000 * 0.1 exactly, not a sum of 0.1s
    assert values[3] == 0.3


def test_staged_changes_apply_between_ticks_and_together(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        parameters: {gain: 2}
        blocks:
          one: {type: Constant, params: {value: 1}, rate: 1}
          a: {type: Gain, params: {k: $gain}}
          b: {type: Gain, params: {k: $gain}}
          c: {type: Gain, params: {k: 5}}
        links: [one.y -> a.u, one.y -> b.u, one.y -> c.u]
    """)
    sim = Simulator(compile_file(path), log=["a.y", "b.y", "c.y"])
    sim.start()
    sim.advance(2)
    version = sim.stage({"gain": 3, "c.k": 7})
    assert sim.version == 0  # nothing applies until the next tick starts
    sim.advance(2)
    assert sim.version == version
    values = {name: [float(v) for v in vals] for name, (_, vals) in sim.recorded().items()}
    assert values == {"a.y": [2, 2, 3, 3], "b.y": [2, 2, 3, 3], "c.y": [5, 5, 7, 7]}


def test_staging_rejects_bad_requests_whole(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        blocks:
          one: {type: Constant, params: {value: 1}}
          sat: {type: Saturation, params: {lower: -1, upper: 1}}
          sum: {type: Sum, params: {signs: "+"}}
        links: [one.y -> sat.u, sat.y -> sum.u1]
    """)
    sim = Simulator(compile_file(path))
    with pytest.raises(GraphError, match="signs.*not tunable"):
        sim.stage({"sum.signs": "++"})
    with pytest.raises(GraphError, match="lower"):
        sim.stage({"sat.lower": 2.0})  # above upper: the block's own check refuses it
    with pytest.raises(GraphError, match="did you mean 'sat.upper'"):
        sim.stage({"sat.uper": 2.0})
    assert sim.model.by_path["sat"].block.lower == -1.0


def test_constant_blocks_are_recomputed_after_tuning(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        blocks:
          c: {type: Constant, params: {value: 1}}
          g: {type: Gain, rate: 1}
        links: [c.y -> g.u]
    """)
    sim = Simulator(compile_file(path), log=["g.y"])
    sim.start()
    sim.advance(1)
    sim.stage({"c.value": 4})
    sim.advance(1)
    assert [float(v) for v in sim.recorded()["g.y"][1]] == [1.0, 4.0]


def test_a_change_staged_before_the_start_is_in_force_from_the_first_step(write_graph):
    """As if built with the value: the constant blocks' one step at the start already has
    it (a logged constant signal has one sample, the new value), and so has tick 0."""
    path = write_graph("""
        servolink: 1
        rate: 1
        parameters: {level: 1}
        blocks:
          c: {type: Constant, params: {value: "$level"}}
          k: {type: Gain, params: {k: 2}}
          g: {type: Gain, rate: 1}
        links: [c.y -> k.u, c.y -> g.u]
    """)
    sim = Simulator(compile_file(path), log=["k.y", "g.y"])
    version = sim.stage({"level": 3})
    sim.run(steps=2)
    built = Simulator(compile_file(path, {"level": 3}), log=["k.y", "g.y"])
    built.run(steps=2)
    for name in ("k.y", "g.y"):
        assert [float(v) for v in sim.recorded()[name][1]] == \
            [float(v) for v in built.recorded()[name][1]]
        assert list(sim.recorded()[name][0]) == list(built.recorded()[name][0])
    assert [float(v) for v in sim.recorded()["k.y"][1]] == [6.0]
    assert sim.version == version and sim.applied_at[version] == 0


def test_a_failing_block_is_named(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        blocks:
          v: {type: Constant, params: {value: [1, 2, 3]}}
          split: {type: Demux, rate: 1, params: {count: 2}}
        links: [v.y -> split.u]
    """)
    from servolink.runtime.run.scheduler import RunError
    with pytest.raises((RunError, GraphError), match="split"):
        Simulator(compile_file(path)).run(steps=2)


def test_rt_c_a_zoh_samples_and_misses_short_events(write_graph):
    # RT-C: a detection flag that is 1 only between two slow hits (t = 0.3 .. 0.5) is
    # never seen by the 1 Hz side: a ZOH samples, it does not aggregate.
    path = write_graph("""
        servolink: 1
        rate: 0.1
        blocks:
          rise: {type: Step, params: {step_time: 0.3, final: 1}}
          fall: {type: Step, params: {step_time: 0.6, final: 1}}
          pulse: {type: Sum, params: {signs: "+-"}}
          to_slow: {type: RateTransition, rate: 1.0}
        links: [rise.y -> pulse.u1, fall.y -> pulse.u2, pulse.y -> to_slow.in]
    """)
    log = _run(path, 21, ["pulse.y", "to_slow.out"])
    assert log["pulse.y"][1][:7] == [0, 0, 0, 1, 1, 1, 0]
    assert log["to_slow.out"][1] == [0.0, 0.0, 0.0]


def test_threads_give_identical_results(write_graph):
    write_graph("""
        servolink: 1
        inputs: [u]
        outputs: [y]
        blocks:
          g: {type: Gain, params: {k: 3}}
          d: {type: UnitDelay}
          s: {type: Sum, params: {signs: "++"}}
        links: [u -> g.u, g.y -> s.u1, d.y -> s.u2, s.y -> d.u, s.y -> y]
    """, "branch.yaml")
    path = write_graph("""
        servolink: 1
        rate: 0.1
        threads: 3
        blocks:
          src: {type: Sine, params: {frequency: 3}}
          left: {subsystem: branch.yaml}
          right: {subsystem: branch.yaml}
          third: {subsystem: branch.yaml}
          join: {type: Sum, params: {signs: "+-+"}}
        links:
          - src.y -> left.u, right.u, third.u
          - left.y -> join.u1
          - right.y -> join.u2
          - third.y -> join.u3
    """)
    runs = {}
    for threads in (1, 3):
        sim = Simulator(compile_file(path), log=["join.y", "left/s.y"], threads=threads)
        sim.run(steps=200)
        runs[threads] = {n: [float(v) for v in vals] for n, (_, vals) in sim.recorded().items()}
        # both ways ran (the first 2 x PROBE ticks alternate), whichever was kept after
        assert all(layer.measured for layer in sim.layers) and bool(sim.layers) == (threads > 1)
    assert runs[1] == runs[3]
    from servolink.runtime.run import concurrency
    model = compile_file(path)
    task = [cb for cb in model.blocks if cb.output_task is not None]
    layers = concurrency.layers(task, model)
    assert [sorted({cb.path.split("/")[0] for unit in layer for cb in unit}) for layer in layers] \
        == [["src"], ["left", "right", "third"], ["join"]]


def test_an_error_in_a_concurrent_unit_names_the_block(write_graph):
    write_graph("""
        servolink: 1
        inputs: [u]
        outputs: [y]
        blocks:
          split: {type: Demux, params: {count: 2}}
        links: [u -> split.u, split.y1 -> y]
    """, "bad.yaml")
    path = write_graph("""
        servolink: 1
        rate: 1
        threads: 2
        blocks:
          v: {type: Constant, params: {value: [1, 2, 3]}, rate: 1}
          a: {subsystem: bad.yaml}
          b: {type: Gain}
        links: [v.y -> a.u, v.y -> b.u]
    """)
    from servolink.runtime.run.scheduler import RunError
    with pytest.raises((RunError, GraphError), match="a/split"):
        Simulator(compile_file(path)).run(steps=1)


def test_failed_start_stops_what_started_and_a_run_happens_once(write_graph):
    from servolink.runtime.api.block import Block, In
    from servolink.runtime.run.scheduler import RunError
    from servolink.runtime.api import registry
    events = []

    class Recorder(Block):
        """Records its start and stop."""

        inputs = (In("u"),)

        def start(self):
            events.append(("start", self.path))

        def output(self, u):
            return None

        def stop(self):
            events.append(("stop", self.path))

    class Broken(Block):
        """Fails to start."""

        inputs = (In("u"),)

        def start(self):
            raise OSError("device busy")

        def output(self, u):
            return None

    for cls in (Recorder, Broken):
        registry.register(cls)
    try:
        path = write_graph("""
            servolink: 1
            rate: 1
            blocks:
              c: {type: Clock}
              first: {type: Recorder}
              bad: {type: Broken}
              last: {type: Recorder}
            links: [c.y -> first.u, c.y -> bad.u, c.y -> last.u]
        """)
        with pytest.raises(RunError, match="bad: start failed: OSError: device busy"):
            Simulator(compile_file(path)).run(steps=3)
        assert events == [("start", "first"), ("stop", "first")]
        ok = write_graph("""
            servolink: 1
            rate: 1
            blocks: {c: {type: Clock}, only: {type: Recorder}}
            links: [c.y -> only.u]
        """, "ok.yaml")
        sim = Simulator(compile_file(ok))
        assert sim.run(steps=2) == 2
        with pytest.raises(RunError, match="has ended"):
            sim.run(steps=2)
    finally:
        for cls in (Recorder, Broken):
            registry._registry.pop(cls.type_name)


def test_branch_threads_runner_spreads_units_and_reports_the_first_error():
    """concurrency.Runner: every unit runs once per layer whatever the thread count (more
    units than threads included), the layer is complete when run() returns, and a
    failing unit's error is raised after the others have finished."""
    from servolink.runtime.run import concurrency

    for threads in (2, 3):
        runner = concurrency.Runner(threads)
        try:
            seen = []
            fns = [lambda k, i=i, seen=seen: seen.append((i, k)) for i in range(5)]
            for k in range(20):
                runner.run(fns, k)
                assert sorted(seen) == [(i, k) for i in range(5)]
                seen.clear()

            def boom(k):
                raise ValueError("unit failed")

            done = []
            with pytest.raises(ValueError, match="unit failed"):
                runner.run([lambda k, d=done: d.append(0), boom, lambda k, d=done: d.append(2)], 0)
            assert sorted(done) == [0, 2]
            runner.run(fns[:2], 1)  # still usable after a failure
        finally:
            runner.close()


def test_a_parallel_layer_keeps_the_way_its_measurement_found_fastest():
    """concurrency.Layer against a clock the test moves. Two units, each a head and a
    tail; the second unit's head says, by the thread it runs on, whether heads run on the
    runner's worker, and its tail whether tails do; it then advances the clock by what
    that way 'costs' (table below). The probe ticks take the ways in turn (one thread,
    threads, split); after 3 x PROBE ticks the cheapest is kept. Every EVERY ticks the
    kept way's recent median is compared with its measurement: the first check finds it
    unchanged (no measuring), then the costs change (the kept way 3x slower), and the
    next check measures again and keeps the new cheapest. Every head and tail runs
    exactly once per tick, and in the split way no tail starts before both heads end."""
    import threading

    from servolink.runtime.run import concurrency

    now = [0.0]
    cost = {"one thread": 2.0, "threads": 3.0, "split": 1.0}
    ran, seen = [], []

    def worker() -> bool:
        return threading.current_thread() is not threading.main_thread()

    def head(k, i):
        ran.append(("head", i, k))
        if i == 1:
            seen.append(worker())

    def tail(k, i):
        ran.append(("tail", i, k))
        if i == 1:
            heads_on_worker = seen[-1]
            way = "one thread" if not heads_on_worker else "threads" if worker() else "split"
            seen.append(way)
            now[0] += cost[way]

    def whole(i):
        return lambda k: (head(k, i), tail(k, i))

    runner = concurrency.Runner(2)
    layer = concurrency.Layer(runner, [whole(0), whole(1)],
                              ([lambda k: head(k, 0), lambda k: head(k, 1)],
                               [lambda k: tail(k, 0), lambda k: tail(k, 1)]),
                              clock=lambda: now[0])
    probe, every = 3 * layer.PROBE, layer.EVERY
    ways = []
    try:
        for k in range(probe + 2 * every + probe + 5):
            if k == probe + every + 5:  # after the first check
                cost = {"one thread": 2.0, "threads": 1.0, "split": 3.0}
            layer(k)
            assert sorted(ran) == sorted((part, i, k) for part in ("head", "tail")
                                         for i in (0, 1))
            if seen[-1] == "split":
                assert [p for p, _i, _k in ran[-2:]] == ["tail", "tail"]
            ran.clear()
            ways.append(seen[-1])
        in_turn = ["one thread", "threads", "split"] * layer.PROBE
        assert ways[:probe] == in_turn
        second = probe + 2 * every  # the check at the end of the second EVERY ticks kept
        assert set(ways[probe:second]) == {"split"}  # the first check: no drift
        assert ways[second:second + probe] == in_turn
        assert set(ways[second + probe:]) == {"threads"}
        assert layer.measured == [{"one thread": 2.0, "threads": 3.0, "split": 1.0},
                                  {"one thread": 2.0, "threads": 1.0, "split": 3.0}]
    finally:
        runner.close()
