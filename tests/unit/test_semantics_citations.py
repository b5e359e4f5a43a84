"""docs/semantics.md names the test that checks each rule and worked example
(`tests/...py::function`): every one of those tests exists, so the document cannot point
at tests that moved or were renamed."""
import os
import re

from tests.paths import REPO

CITATION = re.compile(r"(tests/[\w/]+\.py)::(\w+)")


def test_every_cited_test_exists():
    with open(os.path.join(REPO, "docs", "semantics.md")) as handle:
        cited = CITATION.findall(handle.read())
    assert len(cited) > 50  # the worked examples and rules cite their tests
    missing = []
    for path, function in cited:
        full = os.path.join(REPO, path)
        if not os.path.exists(full):
            missing.append(f"{path} (no such file)")
            continue
        with open(full) as handle:
            if not re.search(rf"^\s*(async )?def {function}\b", handle.read(), re.M):
                missing.append(f"{path}::{function}")
    assert missing == []


def test_no_citation_uses_a_file_name_that_no_longer_exists():
    with open(os.path.join(REPO, "docs", "semantics.md")) as handle:
        text = handle.read()
    names = set(re.findall(r"(?<![/\w])(test_\w+\.py)", text))
    assert names == set(), f"cite these with their path under tests/: {sorted(names)}"
