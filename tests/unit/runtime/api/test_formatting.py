"""The one rule for user-written format strings (runtime/api/formatting.py): named fields
from the block's list only, no attribute access, indexing, conversion or nested field,
widths and precisions at most 64; and render() formats exactly as str.format would."""
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.formatting import MAX_WIDTH, check_format, check_spec, render

SERVO = {"channel": 0, "angle": 90.0, "index": 0}


def refused(text, fields=SERVO, **kw):
    with pytest.raises(GraphError) as info:
        check_format(text, fields, param="template", **kw)
    assert info.value.param == "template"
    return str(info.value)


def test_the_width_bound_is_64():
    assert MAX_WIDTH == 64


@pytest.mark.parametrize("text", [
    "S{channel}:{angle:.1f}\n", "{angle:.0f}", "#{index} {angle:+06.1f}", "{angle:>64}",
    "{angle:.64f}", "{angle:*^12.3f}", "{angle:,.2f}", "{channel:04d}", "{{literal}} {angle}",
    "no fields", "", "{angle:e}", "{angle:%}", "{channel:x}",
])
def test_templates_the_rule_accepts(text):
    check_format(text, SERVO, param="template")


@pytest.mark.parametrize("text, says", [
    ("{angle.__class__.__mro__}", "no attribute access or indexing"),
    ("{angle.real}", "no attribute access or indexing"),
    ("{angle[0]}", "no attribute access or indexing"),
    ("{angle:>1999999999}", "the width 1999999999 is above 64"),
    ("{angle:65}", "the width 65 is above 64"),
    ("{angle:065.1f}", "the width 65 is above 64"),
    ("{angle:.65f}", "the precision 65 is above 64"),
    ("{angle:.1999999999f}", "the precision 1999999999 is above 64"),
    ("{angle:{channel}}", "nested {} field"),
    ("{angle:>{channel}.1f}", "nested {} field"),
    ("{angle!r}", "conversion (!r)"),
    ("{angle!s}", "conversion (!s)"),
    ("{angle!a}", "conversion (!a)"),
    ("{}", "positional field {}"),
    ("{0}", "positional field {0}"),
    ("{pos}", "uses the field {pos}"),
    ("{angle:d}", "cannot format"),           # a spec that does not suit a float
    ("{angle:.1q}", "not a supported format spec"),
    ("S{channel", "not a format template"),
    ("}", "not a format template"),
])
def test_templates_the_rule_refuses_name_the_parameter_and_the_fields(text, says):
    message = refused(text)
    assert message.startswith(f"parameter 'template': {text!r}")
    assert says in message
    assert "{channel}, {angle}, {index}" in message  # the hint lists the accepted fields


def test_where_names_the_part_of_a_parameter():
    message = refused("a{n}", {"steps": 1, "motor": 0}, where="motor 0 cw")
    assert message == ("parameter 'template': motor 0 cw: 'a{n}' uses the field {n}; "
                       "accepted: the fields {steps}, {motor}")


def test_text_without_fields_accepts_none():
    check_format("U\n", {}, param="request")
    with pytest.raises(GraphError, match=r"parameter 'request': '\{x\}' uses the field "
                                         r"\{x\}; accepted: no \{\} field"):
        check_format("{x}", {}, param="request")
    with pytest.raises(GraphError, match="parameter 'request'.*not a format template"):
        check_format("{", {}, param="request")


def test_numbered_patterns_take_one_positional_field():
    for ok in ("left_{:04d}.png", "f_{0}.png", "f_{:>64}.png", "latest.png"):
        check_format(ok, {}, param="pattern", positional=(0, 12345))
    for bad, says in [("f_{n}.png", "uses the field {n}"),
                      ("f_{:>1999999999}.png", "the width 1999999999 is above 64"),
                      ("f_{0.__class__}.png", "no attribute access"),
                      ("f_{0[0]}.png", "no attribute access"),
                      ("f_{1}.png", "positional field {1}"),
                      ("f_{!r}.png", "conversion"),
                      ("f_{:s}.png", "cannot format the number 0")]:
        with pytest.raises(GraphError) as info:
            check_format(bad, {}, param="pattern", positional=(0, 12345))
        text = str(info.value)
        assert text.startswith("parameter 'pattern': ") and says in text, text
        assert "one {} field (the number)" in text


@pytest.mark.parametrize("spec", ["", ".4f", "g", "8.3e", "+.2g", ">64", ".64f", "_.1f"])
def test_number_specs_the_rule_accepts(spec):
    check_spec(spec, param="format")


@pytest.mark.parametrize("spec, says", [
    (">1999999999", "the width 1999999999 is above 64"),
    ("1999999999", "the width 1999999999 is above 64"),
    (".100f", "the precision 100 is above 64"),
    ("{x}", "nested {} field"),
    (">{w}", "nested {} field"),
    ("d", "cannot format the number 1.5"),
    ("4q", "not a supported format spec"),
])
def test_number_specs_the_rule_refuses(spec, says):
    with pytest.raises(GraphError) as info:
        check_spec(spec, param="format")
    text = str(info.value)
    assert info.value.param == "format"
    assert text.startswith(f"parameter 'format': {spec!r}") and says in text, text
    assert "at most 64" in text


def test_render_formats_as_before():
    assert render("S{channel}:{angle:.1f}\n", channel=3, angle=45.25, index=0) == "S3:45.2\n"
    assert render("#{index} {angle:+06.1f}", channel=3, angle=45.5, index=1) == "#1 +045.5"
    assert render("X {x:.2f} Y {y:.2f} Z {z:.2f} m", x=0.1234, y=-0.5, z=2.333) == \
        "X 0.12 Y -0.50 Z 2.33 m"
    assert render("a{steps}", steps=12, motor=0) == "a12"
    assert render("{{{steps}}}", steps=7) == "{7}"


def test_render_refuses_what_the_check_refuses():
    # a template set behind check()'s back does not run
    for text in ("{x.__class__}", "{x:>100000000}", "{y}", "{x!r}"):
        with pytest.raises(GraphError, match="accepted: the fields {x}"):
            render(text, x=1.0)
