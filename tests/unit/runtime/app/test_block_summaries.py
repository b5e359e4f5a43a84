"""`servolink blocks`: each block's summary is its docstring's first sentence, whole."""
import re

from servolink.runtime.api import registry
from servolink.runtime.app.cli import main
from servolink.runtime.app.reference import block_summary

WIDTH = 100  # the listing's line width (wrapped, never cut)
# a sentence ends with . ! or ?, possibly followed by a closing bracket or quote
SENTENCE_END = re.compile(r"[.!?][)\]'\"`]*\Z")


def _listing() -> dict[str, str]:
    """Parse the printed listing: block name -> its summary, continuation lines joined."""
    text = block_summary(registry.all_blocks())
    body, footer = text.split("\n\n")
    assert footer == "`servolink blocks TYPE` prints one block's reference."
    summaries: dict[str, str] = {}
    name = None
    for line in body.splitlines():
        assert len(line) <= WIDTH, line
        if line.startswith(" "):
            assert name is not None and line[:37].strip() == ""
            summaries[name] += " " + line.strip()
        else:
            name, family, summary = line.split(None, 2)
            assert family == registry.get(name).family
            assert line.index(summary) == 37  # the summary column
            summaries[name] = summary
    return summaries


def _words(text: str) -> str:
    return " ".join(text.split())


def test_every_summary_is_a_whole_first_sentence():
    summaries = _listing()
    assert set(summaries) == set(registry.all_blocks())
    for name, summary in summaries.items():
        assert SENTENCE_END.search(summary), (name, summary)
        # the summary is the start of the docstring's first paragraph, in whole words
        # (a paragraph introducing a display with ':' ends with '.' here instead)
        first = _words(registry.get(name).doc().split("\n\n")[0])
        stem = summary[:-1] if summary.endswith(".") else summary
        assert first.startswith(stem), (name, summary, first)
        assert first[len(stem):len(stem) + 1] in ("", ".", ":", "!", "?"), (name, summary)


def test_summaries_worked_by_hand():
    summaries = _listing()
    # a first sentence over three docstring lines, joined (it was cut after "anti-windup,")
    assert summaries["DiscretePID"] == (
        "Discrete PID controller with derivative filter, output limits, anti-windup, "
        "tracking and external reset (docs/semantics.md section 8, after Simulink's "
        "Discrete PID Controller).")
    # over two lines; the '.md' and the 'e.g.'-free text hold no false sentence end
    assert summaries["StereoCamera"] == (
        "Two cameras captured as a pair: the on-robot replacement of SyntheticStereo (same "
        "`left` and `right` outputs).")
    # a one-line first sentence, unchanged
    assert summaries["Counter"] == ("Count up to a limit and wrap to 0 (Counter Limited / "
                                    "Free-Running / DSP Counter).")
    # a first paragraph that introduces the equations with ':' ends as a sentence
    assert summaries["DiscreteStateSpace"] == ("Discrete state-space system (after "
                                               "Simulink's Discrete State-Space).")


def test_the_cli_prints_the_wrapped_listing(capsys):
    assert main(["blocks"]) == 0
    out = capsys.readouterr().out
    assert out == block_summary(registry.all_blocks()) + "\n"
    row = next(i for i, line in enumerate(out.splitlines()) if line.startswith("DiscretePID "))
    lines = out.splitlines()
    assert lines[row + 1].startswith(" " * 37) and "Controller)." in " ".join(lines[row:row + 3])
