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


# -- installing: servolink is not on PyPI; the Bookworm pins are in the commands -------------

CONSTRAINTS = os.path.join(REPO, "deploy", "pi-bookworm-constraints.txt")
PI_DOC = os.path.join(DOCS, "raspberry-pi.md")
USES_CONSTRAINTS = re.compile(r"(^|\s)-c\s+deploy/pi-bookworm-constraints\.txt(\s|$)")


def _pins(path):
    pins = {}
    for line in _read(path).splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            pin = re.fullmatch(r"([A-Za-z0-9_.-]+)\s*(==|<|<=)\s*(\S+)", line)
            name, op, version = pin.groups()
            pins[name.lower()] = (op, tuple(int(p) for p in version.split(".")))
    return pins


def test_the_bookworm_constraints_keep_numpy_1_and_opencv_below_4_12():
    pins = _pins(CONSTRAINTS)
    op, version = pins["numpy"]
    assert op == "==" and version[0] == 1 and version[:2] >= (1, 24)  # apt's 1.24.2
    op, version = pins["opencv-python-headless"]
    assert op in ("==", "<", "<=") and version < (4, 12)  # 4.12 requires numpy >= 2
    assert op != "<" or version <= (4, 12)


def _commands(text):
    """The shell commands of every ```sh block (continuation lines joined), by block."""
    blocks = []
    for block in re.findall(r"```(?:sh|bash)\n(.*?)```", text, re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        blocks.append([line.split(" #", 1)[0].strip() for line in joined.splitlines()
                       if line.strip() and not line.strip().startswith("#")])
    return blocks


def test_the_pi_docs_bookworm_pip_commands_use_the_constraints():
    """Every pip install or download beside apt's numpy (a venv with
    --system-site-packages, the wheelhouse, fmpy) is pinned with -c."""
    checked = []
    for block in _commands(_read(PI_DOC)):
        text = " ".join(block)
        bookworm = ("--system-site-packages" in text or "pip download" in text
                    or "fmpy" in text)
        for command in block:
            if not re.search(r"\bpip (install|download)\b", command) or \
                    "--upgrade pip" in command:
                continue
            if bookworm:
                assert USES_CONSTRAINTS.search(command), command
                checked.append(command)
    assert len(checked) >= 5, checked  # online, wheelhouse, offline, fmpy and its deps
    assert any("pip download" in c and "--platform manylinux2014_aarch64" in c and
               "--python-version 3.11" in c and "--only-binary=:all:" in c for c in checked)
    assert os.path.isfile(CONSTRAINTS)


def _text_files():
    yield README
    for name in sorted(os.listdir(DOCS)):
        if name.endswith(".md"):
            yield os.path.join(DOCS, name)
    for top in ("runtime", "blocks", "codegen", "benchmarks"):
        for folder, _, files in os.walk(os.path.join(REPO, top)):
            for name in files:
                if name.endswith((".py", ".md", ".sh")):
                    yield os.path.join(folder, name)


# `pip install ... servolink` or `servolink[extra]` by its bare name (not a path such as
# `.`, `'.[tune]'`, `dist/servolink-0.1.0-py3-none-any.whl[tune]`): PyPI has no servolink
BARE_NAME = re.compile(r"pip\s+install\b[^\n`]*?(?<![\w/.~-])servolink(?![\w/-])")


def test_no_document_or_hint_installs_servolink_by_name():
    found = []
    for path in _text_files():
        for number, line in enumerate(_read(path).splitlines(), 1):
            if BARE_NAME.search(line):
                found.append(f"{os.path.relpath(path, REPO)}:{number}: {line.strip()}")
    assert not found, "\n".join(found)
