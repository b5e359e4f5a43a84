import textwrap

import pytest



@pytest.fixture
def write_graph(tmp_path):
    """Write YAML text (dedented) to tmp_path/name and return its path as a string."""

    def write(text: str, name: str = "graph.yaml") -> str:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text).lstrip("\n"))
        return str(path)

    return write
