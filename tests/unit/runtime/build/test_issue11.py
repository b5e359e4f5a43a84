"""Issue 11: generated names, size bounds, big numbers and misleading messages.

Each test names the item of the issue it checks. Expected files, lines and messages are
written by hand from the graph text in the test.
"""
from __future__ import annotations

from servolink.runtime.app.cli import main
from servolink.runtime.build.compiler import compile_file

# -- item 5: inserted rate transitions never share a name -------------------------------

SUB_A = """
    servolink: 1
    outputs: [y]
    blocks:
      a: {type: Constant, rate: 0.1, params: {value: 1.0}}
    links:
      - a.y -> y
"""


def _source_of(model, path: str) -> str:
    """The real signal behind `path`'s first input, through an inserted transition."""
    cb = model.by_path[path]
    producer = model.signals[cb.in_slots[0]].producer
    rt = model.by_path[producer]
    assert rt.inserted, producer
    return model.signals[rt.in_slots[0]].name


def test_inserted_transitions_of_s_a_and_s_slash_a_are_two(write_graph):
    # before: both were 'rt_s_a_y_to_1s'; the second replaced the first, so p1 printed
    # s_a's signal (2.0) instead of s/a's (1.0)
    write_graph(SUB_A, "sub.yaml")
    path = write_graph("""
        servolink: 1
        auto_rate_transition: true
        blocks:
          s: {subsystem: sub.yaml}
          s_a: {type: Constant, rate: 0.1, params: {value: 2.0}}
          p1: {type: Gain, rate: 1.0}
          p2: {type: Gain, rate: 1.0}
        links:
          - s.y -> p1.u
          - s_a.y -> p2.u
    """)
    model = compile_file(path)
    names = [t.path for t in model.inserted_transitions]
    assert len(names) == 2 and len(set(names)) == 2, names
    assert _source_of(model, "p1") == "s/a.y"
    assert _source_of(model, "p2") == "s_a.y"


def test_user_block_named_like_an_old_inserted_transition(write_graph, capsys):
    # before: a KeyError traceback (the user's block was replaced by the transition)
    path = write_graph("""
        servolink: 1
        auto_rate_transition: true
        blocks:
          src: {type: Constant, rate: 0.1, params: {value: 1.0}}
          slow: {type: Gain, rate: 1.0}
          rt_src_y_to_1s: {type: Gain, rate: 1.0}
        links:
          - src.y -> slow.u, rt_src_y_to_1s.u
    """)
    model = compile_file(path)
    assert model.by_path["rt_src_y_to_1s"].block.type_name == "Gain"
    assert not model.by_path["rt_src_y_to_1s"].inserted
    assert [t.path for t in model.inserted_transitions] == ["rt:src:y:1s"]
    assert main(["check", path]) == 0
    out = capsys.readouterr().out
    assert "rt:src:y:1s: src.y (0.1 s) -> 1 s  [ZOH]  inserted automatically" in out


def test_two_rates_printed_alike_get_two_transitions(write_graph):
    # 1 s and 1.0000001 s are both '1s' in %g: the second transition is 'rt:src:y:1s:2'
    path = write_graph("""
        servolink: 1
        auto_rate_transition: true
        blocks:
          src: {type: Constant, rate: 0.0000001, params: {value: 1.0}}
          g1: {type: Gain, rate: 1.0}
          g2: {type: Gain, rate: 1.0000001}
        links:
          - src.y -> g1.u, g2.u
    """)
    model = compile_file(path)
    assert sorted(t.path for t in model.inserted_transitions) == ["rt:src:y:1s",
                                                                   "rt:src:y:1s:2"]
    assert _source_of(model, "g1") == _source_of(model, "g2") == "src.y"
