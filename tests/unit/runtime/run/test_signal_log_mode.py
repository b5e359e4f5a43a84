"""A --log file gets the mode an ordinary open() would give it: 0666 less the umask."""
import os
import stat

import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.signal_log import write_log

RECORDED = {"pid.u": (np.array([0.0, 0.1]), [1.5, np.array([2.5])]),
            "error.y": (np.array([0.0]), [True])}


@pytest.fixture
def umask():
    """Set the umask for one test, and put the old one back afterwards."""
    old = os.umask(0o022)
    yield os.umask
    os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_log_mode_follows_the_umask(umask, tmp_path, suffix, mask, expected):
    umask(mask)
    log = tmp_path / f"run{suffix}"
    write_log(str(log), RECORDED)
    plain = tmp_path / f"plain{suffix}"
    with open(plain, "w"):
        pass
    # 0o666 & ~mask, worked out: 022 -> 644, 077 -> 600, 002 -> 664; same as open()
    assert _mode(log) == expected == _mode(plain)
    assert sorted(os.listdir(tmp_path)) == sorted([log.name, plain.name])  # no temp left


def test_rewriting_a_log_replaces_it_with_the_umask_mode(umask, tmp_path):
    umask(0o022)
    log = tmp_path / "run.csv"
    log.write_text("old\n")
    os.chmod(log, 0o600)
    write_log(str(log), RECORDED)
    assert _mode(log) == 0o644
    lines = log.read_text().splitlines()
    assert lines == ["signal,time,value", "pid.u,0.0,1.5", "pid.u,0.1,2.5", "error.y,0.0,1"]


def test_a_failed_write_leaves_no_temporary_file(umask, tmp_path):
    umask(0o022)
    (tmp_path / "run.csv").mkdir()  # the log's name is taken by a folder: cannot replace
    with pytest.raises(GraphError, match="cannot write the log"):
        write_log(str(tmp_path / "run.csv"), RECORDED)
    assert os.listdir(tmp_path) == ["run.csv"]
