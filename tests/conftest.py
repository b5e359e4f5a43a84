import os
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


@pytest.fixture
def peers(tmp_path):
    """make(respond=None, link=None): the device end of a real pseudo-terminal
    (tests/unit/blocks/test_io_serial.py's FakePeer), optionally behind a symlink that is
    re-pointed as udev does; every one made disappears at the end of the test."""
    from tests.unit.blocks.test_io_serial import FakePeer
    made = []

    def make(respond=None, link=None):
        peer = FakePeer(respond)
        made.append(peer)
        if link is not None:
            tmp = str(link) + ".new"
            os.symlink(peer.name, tmp)
            os.replace(tmp, link)  # re-point atomically, as udev does
        return peer

    yield make
    for peer in made:
        if not peer._stop:
            peer.disappear()
