"""The commands the documents tell a person to type: they work as written from the
checkout (README.md's first two are also run by CI, verbatim)."""
import os
import re

from tests.paths import REPO

README = os.path.join(REPO, "README.md")
DOCS = os.path.join(REPO, "docs")

FIRST_TWO = [
    "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/servolink run "
    "graphs/red_object_localization.yaml",
    "python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/python -m pytest",
]
ACTIVATE = re.compile(r"^(\.|source) (\S*/)?\.venv/bin/activate\b")


def _read(path):
    with open(path, encoding="utf-8") as handle:
        return handle.read()


def _shell_lines(text):
    """The command lines of every ```sh block, in order (comments and blanks dropped)."""
    lines = []
    for block in re.findall(r"```(?:sh|bash|console)\n(.*?)```", text, re.S):
        for line in block.splitlines():
            line = line.strip()
            if line and not line.startswith("#"):
                lines.append(line)
    return lines


def test_readme_first_two_commands_are_unchanged():
    assert _shell_lines(_read(README))[:2] == FIRST_TWO


def test_readme_activates_the_venv_before_a_bare_servolink():
    """Past the set-up lines (which call .venv/bin/... themselves), a command that starts
    with `servolink` needs the venv on PATH: `. .venv/bin/activate` must come first."""
    activated = False
    bare = []
    for line in _shell_lines(_read(README))[2:]:
        if ACTIVATE.match(line):
            activated = True
        elif line.split()[0] == "servolink" and not activated:
            bare.append(line)
    assert not bare, f"servolink called before `. .venv/bin/activate`: {bare[:3]}"
