"""Every block that takes a user-written format string refuses the attack strings of
issue 11 (attribute access, huge widths) with a message naming the parameter and the
accepted fields, through the one check of runtime/api/formatting.py; the templates it
accepts render exactly as before (expected outputs written by hand); and live tuning's
trial refuses a bad label before anything changes."""
import os

import cv2
import numpy as np
import pytest

from servolink.blocks.vision import draw_overlay
from servolink.runtime.api import registry
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate
from servolink.runtime.build.compiler import compile_file

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
SERVO_FIELDS = "{channel}, {angle}, {index}"
STEPPER_FIELDS = "{steps}, {motor}"
OVERLAY_FIELDS = "{x}, {y}, {z}, {x_cm}, {y_cm}, {z_cm}, {i}, {u}, {v}"
PATTERN_FIELDS = "one {} field (the number)"


def refusal(type_name, params):
    """The GraphError of constructing the block (which runs check())."""
    with pytest.raises(GraphError) as info:
        registry.get(type_name)("b", params)
    return info.value


CASES = [
    # block, params, parameter named, the accepted fields in the hint, what it says
    ("ServoSerial", {"port": "loop://", "template": "{angle.__class__.__mro__}"},
     "template", SERVO_FIELDS, "no attribute access or indexing"),
    ("ServoSerial", {"port": "loop://", "template": "{angle:>1999999999}"},
     "template", SERVO_FIELDS, "the width 1999999999 is above 64"),
    ("ServoSerial", {"port": "loop://", "template": "S{channel}:{angle!r}"},
     "template", SERVO_FIELDS, "conversion"),
    ("ServoSerial", {"port": "loop://", "init": "{angle}"}, "init", "no {} field",
     "uses the field {angle}"),
    ("StepperSerial", {"port": "loop://", "templates": {"cw": "a{steps.__class__}",
                                                        "ccw": "b{steps}"}},
     "templates", STEPPER_FIELDS, "motor 0 cw: 'a{steps.__class__}'"),
    ("StepperSerial", {"port": "loop://", "templates": [
        {"cw": "a{steps}", "ccw": "b{steps}"}, {"cw": "c{steps}", "ccw": "d{steps:>1999999999}"}]},
     "templates", STEPPER_FIELDS, "motor 1 ccw: 'd{steps:>1999999999}': the width"),
    ("StepperSerial", {"port": "loop://", "safe_command": "{motor}"}, "safe_command",
     "no {} field", "uses the field {motor}"),
    ("UltrasonicSerial", {"port": "loop://", "request": "{0.__class__}"}, "request",
     "no {} field", "no attribute access or indexing"),
    ("DrawOverlay", {"label": "{x:>100000000}"}, "label", OVERLAY_FIELDS,
     "the width 100000000 is above 64"),
    ("DrawOverlay", {"label": "{x.__class__.__mro__}"}, "label", OVERLAY_FIELDS,
     "no attribute access or indexing"),
    ("DrawOverlay", {"label": "Z {z:.{i}f}"}, "label", OVERLAY_FIELDS, "nested {} field"),
    ("Print", {"format": ">1999999999"}, "format", "at most 64",
     "the width 1999999999 is above 64"),
    ("ImageWriter", {"folder": "out", "pattern": "f_{:>1999999999}.png"}, "pattern",
     PATTERN_FIELDS, "the width 1999999999 is above 64"),
    ("ImageWriter", {"folder": "out", "pattern": "f_{0.__class__}.png"}, "pattern",
     PATTERN_FIELDS, "no attribute access or indexing"),
    ("ImageSequence", {"folder": "in", "left_pattern": "l_{:.1999999999}.png"},
     "left_pattern", PATTERN_FIELDS, "the precision 1999999999 is above 64"),
    ("ImageSequence", {"folder": "in", "layout": "side_by_side",
                       "pattern": "f_{0[0]}.png"},
     "pattern", PATTERN_FIELDS, "no attribute access or indexing"),
]


@pytest.mark.parametrize("type_name, params, param, fields, says", CASES,
                         ids=[f"{c[0]}-{c[2]}-{i}" for i, c in enumerate(CASES)])
def test_attack_strings_are_refused_naming_the_parameter_and_fields(type_name, params,
                                                                    param, fields, says):
    exc = refusal(type_name, params)
    text = str(exc)
    assert exc.param == param and exc.path == "b"
    assert text.startswith(f"b: parameter '{param}': "), text
    assert says in text and fields in text, text


def test_servo_templates_render_as_before():
    b = make_block("ServoSerial", port="loop://", channel=[3, 5],
                   template="#{index} S{channel}:{angle:+06.1f}\n")
    b._pins = [3, 5]
    assert b._encode_line(5, 45.5) == b"#1 S5:+045.5\n"
    b = make_block("ServoSerial", port="loop://", channel=7)
    b._pins = [7]
    assert b._encode_line(7, 90.25) == b"S7:90.2\n"  # the default "S{channel}:{angle:.1f}\n"


def test_stepper_templates_render_as_before():
    b = make_block("StepperSerial", port="loop://", end=";",
                   templates=[{"cw": "a{steps}", "ccw": "b{steps}"},
                              {"cw": "M{motor}+{steps:04d}", "ccw": "M{motor}-{steps:04d}"}])
    assert b._encode(0, 12) == b"a12;"
    assert b._encode(0, -3) == b"b3;"
    assert b._encode(1, -12) == b"M1-0012;"
    assert b._encode(1, 0) == b""


def test_print_formats_as_before(capsys):
    b = make_block("Print", label="e", format="+.2f")
    simulate(b, [(1.23456,), (np.array([1.0, -2.5]),)])
    assert capsys.readouterr().out == "t=0.0 e = +1.23\nt=0.1 e = [+1.00 -2.50]\n"


def test_overlay_label_renders_as_before(monkeypatch):
    drawn = []
    real = cv2.putText

    def put_text(img, text, *args):
        drawn.append(text)
        return real(img, text, *args)

    monkeypatch.setattr(draw_overlay.cv2, "putText", put_text)
    image = np.zeros((120, 320, 3), np.uint8)
    centroids = np.array([[40.0, 60.0], [200.0, 60.0]])
    xyz = np.array([[0.1234, -0.5, 2.333], [-0.02, 0.015, 0.255]])
    for label, expected in [(None, ["X 0.12 Y -0.50 Z 2.33 m", "X -0.02 Y 0.01 Z 0.26 m"]),
                            ("#{i} Z {z_cm:.1f} cm u {u:.0f}",
                             ["#0 Z 233.3 cm u 40", "#1 Z 25.5 cm u 200"])]:
        drawn.clear()
        params = {} if label is None else {"label": label}
        b = make_block("DrawOverlay", connected=("image", "centroids", "xyz"), **params)
        simulate(b, [(image, centroids, xyz)])
        # each label is drawn on scratch masks (measuring its ink), then on the image
        assert list(dict.fromkeys(drawn)) == expected


def test_a_bad_label_is_refused_by_tuning_and_changes_nothing():
    model = compile_file(os.path.join(ROOT, "graphs", "red_object_localization.yaml"))
    overlay = model.by_path["overlay"].block
    before = overlay.label
    with pytest.raises(GraphError) as info:
        model.plan_changes({"overlay.label": "{x:>100000000}"})
    text = str(info.value)
    assert text.startswith("overlay: parameter 'label': '{x:>100000000}': the width "
                           "100000000 is above 64"), text
    assert OVERLAY_FIELDS in text
    assert overlay.label == before == "X {x:.2f} Y {y:.2f} Z {z:.2f} m"
    plan = model.plan_changes({"overlay.label": "Z {z:.3f} m"})  # a good one still plans
    assert overlay.label == before
    model.apply(plan)
    assert overlay.label == "Z {z:.3f} m"


def test_a_bad_template_in_a_graph_is_a_located_build_error(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 0.1
        blocks:
          src: {type: Constant, params: {value: 90}}
          servo: {type: ServoSerial, params: {port: "loop://",
                  template: "{angle.__class__.__mro__}"}}
        links:
          - src.y -> servo.angle_deg
        """)
    with pytest.raises(GraphError) as info:
        compile_file(path)
    text = str(info.value)
    assert text.startswith(f"{path}:6: servo: parameter 'template': "), text  # its line
    assert f"accepted: the fields {SERVO_FIELDS}" in text
