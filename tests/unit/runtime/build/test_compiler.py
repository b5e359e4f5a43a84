"""Compiler: subsystems, workspace references, rate propagation, transitions, order."""
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.sampletime import CONSTANT

SCALE = """
servolink: 1
name: scale
inputs: [u]
outputs: [y]
parameters:
  k: 2
  offset: "$k * 10"
blocks:
  gain: {type: Gain, params: {k: $k}}
  bias: {type: Constant, params: {value: $offset}}
  add: {type: Sum, params: {signs: "++"}}
links:
  - u -> gain.u
  - gain.y -> add.u1
  - bias.y -> add.u2
  - add.y -> y
"""


def _values(path, steps=1, signals=(), sets=None):
    sim = Simulator(compile_file(path, sets), log=list(signals))
    sim.run(steps=steps)
    return {n: [float(v) for v in vals] for n, (_, vals) in sim.recorded().items()}


def test_subsystem_used_twice_with_overrides(write_graph):
    write_graph(SCALE, "sub/scale.yaml")
    top = write_graph("""
        servolink: 1
        rate: 1
        parameters: {big: 5}
        blocks:
          one: {type: Constant, params: {value: 1}}
          left: {subsystem: sub/scale.yaml}
          right: {subsystem: sub/scale.yaml, params: {k: "$big + 1"}}
        links:
          - one.y -> left.u, right.u
    """)
    model = compile_file(top)
    paths = {cb.path for cb in model.blocks}
    assert {"left/gain", "left/bias", "left/add", "right/gain", "right/add"} <= paths
    # left: 1*2 + 2*10 = 22; right: k = 6, offset = 60: 1*6 + 60 = 66
    values = _values(top, signals=["left/add.y", "right/add.y"])
    assert values == {"left/add.y": [22.0], "right/add.y": [66.0]}
    # Tuning the top-level workspace value re-evaluates the instance's derived values.
    sim = Simulator(compile_file(top), log=["right/add.y"])
    sim.start()
    sim.advance(1)
    sim.stage({"big": 9})  # k = 10, offset = 100
    sim.advance(1)
    assert [float(v) for v in sim.recorded()["right/add.y"][1]] == [66.0, 110.0]
    sim.stage({"left.k": 3})  # an instance's own workspace value: 1*3 + 30
    sim.advance(1)


def test_set_overrides_structural_and_workspace_parameters(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        parameters: {a: 1}
        blocks:
          x: {type: Constant, params: {value: $a}}
          y: {type: Constant, params: {value: 10}}
          s: {type: Sum, rate: 1, params: {signs: "++"}}
        links: [x.y -> s.u1, y.y -> s.u2]
    """)
    assert _values(path, signals=["s.y"], sets={"s.signs": "-+", "a": 4}) == {"s.y": [6.0]}
    with pytest.raises(GraphError, match="did you mean 'a'"):
        compile_file(path, {"aa": 1})


def test_rate_propagation(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 0.1
        blocks:
          fast: {type: Sine}
          slow: {type: Step, rate: 0.5}
          c: {type: Constant}
          cg: {type: Gain}
          mix: {type: Sum, params: {signs: "++"}}
          hold: {type: RateTransition, rate: 0.1}
          d: {type: UnitDelay}
        links:
          - fast.y -> mix.u1
          - slow.y -> hold.in
          - hold.out -> mix.u2
          - c.y -> cg.u
          - cg.y -> d.u
    """)
    rates = {cb.path: cb.rate for cb in compile_file(path).blocks}
    assert str(rates["fast"]) == "0.1 s" and str(rates["mix"]) == "0.1 s"
    assert str(rates["slow"]) == "0.5 s"
    assert rates["c"] == CONSTANT and rates["cg"] == CONSTANT  # stateless from constants
    assert str(rates["d"]) == "0.1 s"  # stateful: the base rate, never constant


def test_inherited_block_with_two_rates_is_an_illegal_transition(write_graph):
    path = write_graph("""
        servolink: 1
        blocks:
          fast: {type: Sine, rate: 0.1}
          slow: {type: Sine, rate: 0.5}
          mix: {type: Sum, params: {signs: "++"}}
        links:
          - fast.y -> mix.u1
          - slow.y -> mix.u2
    """)
    with pytest.raises(GraphError) as err:
        compile_file(path)
    text = str(err.value)
    assert "graph.yaml:8:" in text and "slow.y" in text and "mix.u2" in text
    assert "RateTransition" in text


def test_automatic_rate_transitions_are_inserted_and_listed(write_graph, capsys):
    path = write_graph("""
        servolink: 1
        auto_rate_transition: true
        blocks:
          fast: {type: Clock, rate: 0.1}
          slow: {type: Gain, rate: 1.0}
          back: {type: Gain, rate: 0.1}
        links:
          - fast.y -> slow.u
          - slow.y -> back.u
    """)
    model = compile_file(path)
    inserted = {t.path: t for t in model.inserted_transitions}
    assert len(inserted) == 2
    modes = sorted(cb.transition_mode for cb in model.blocks if cb.inserted)
    assert modes == ["1/z", "ZOH"]
    from servolink.runtime.app.cli import main
    assert main(["check", path]) == 0
    out = capsys.readouterr().out
    assert out.count("inserted automatically") == 2


def test_execution_order_follows_feedthrough(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        blocks:
          g3: {type: Gain}
          g2: {type: Gain}
          g1: {type: Gain}
          src: {type: Clock}
          delay: {type: UnitDelay}
        links: [src.y -> g1.u, g1.y -> g2.u, g2.y -> g3.u, g3.y -> delay.u]
    """)
    order = [cb.path for cb in compile_file(path).blocks]
    assert order.index("src") < order.index("g1") < order.index("g2") < order.index("g3")
    assert order == ["src", "g1", "g2", "g3", "delay"]  # ties: declaration order


def test_unused_workspace_parameters_are_evaluated_and_checked(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        parameters:
          a: 2
          unused: "$a * 3"
        blocks: {c: {type: Clock}}
        links: []
    """)
    assert compile_file(path).workspace["unused"].value == 6
    bad = write_graph("""
        servolink: 1
        rate: 1
        parameters:
          unused: "$nosuch + 1"
        blocks: {c: {type: Clock}}
        links: []
    """, "bad.yaml")
    with pytest.raises(GraphError, match=r"bad.yaml:4: .*'\$nosuch'"):
        compile_file(bad)


def test_infinity_only_where_it_means_no_limit(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        blocks:
          c: {type: Clock}
          g: {type: Gain}
          sat: {type: Saturation, params: {lower: -.inf, upper: .inf}}
        links: [c.y -> g.u, g.y -> sat.u]
    """)
    compile_file(path)  # open limits are fine
    with pytest.raises(GraphError, match="parameter 'k': inf is not finite"):
        compile_file(path, {"g.k": float("inf")})


def test_pixel_sizes_must_be_whole_numbers():
    from servolink.runtime.api.testing import make_block
    with pytest.raises(GraphError, match=r"parameter 'resolution': \[320.5, 240\] is not whole"):
        make_block("DisparityLocalization", resolution=[320.5, 240])
    assert make_block("DisparityLocalization", resolution=[640, 480]).resolution.tolist() == \
        [640.0, 480.0]
