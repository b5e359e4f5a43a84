"""`servolink install-service GRAPH`: a systemd unit that runs a graph at boot.

The unit runs the servolink of the current interpreter (so the venv it was installed in),
in the graph's folder, restarting on failure. A user unit (the default) goes to
~/.config/systemd/user/; `--system` writes a system unit with User= for
/etc/systemd/system (written where -o says: installing it there needs root).
"""
from __future__ import annotations

import getpass
import os
import re
import shlex
import sys

from ..api.errors import GraphError


def servolink_executable() -> str:
    """The `servolink` script beside the running interpreter (the venv's), else `python -m`."""
    script = os.path.join(os.path.dirname(sys.executable), "servolink")
    if os.path.isfile(script) and os.access(script, os.X_OK):
        return script
    return f"{sys.executable} -m servolink.runtime.app.cli"


def unit_name(graph: str, name: str | None) -> str:
    if name is None:
        stem = os.path.splitext(os.path.basename(graph))[0]
        name = "servolink-" + re.sub(r"[^A-Za-z0-9_.-]", "-", stem)
    name = name.removesuffix(".service")
    if not re.fullmatch(r"[A-Za-z0-9_.@-]+", name):
        raise GraphError(f"--name {name!r} is not a systemd unit name",
                         hint="letters, digits and _ . - @ only")
    return name


# `servolink run` options that name a file or folder: made absolute, because the unit runs
# in the graph's folder, not where install-service was typed
PATH_OPTIONS = ("--target", "--params", "--log", "--record", "--replay")


def absolute_paths(run_args: list[str]) -> list[str]:
    """`run_args` with the values of PATH_OPTIONS absolute (from the current folder)."""
    out, take = [], False
    for arg in run_args:
        if take:
            out.append(os.path.abspath(os.path.expanduser(arg)))
            take = False
            continue
        option, eq, value = arg.partition("=")
        if option in PATH_OPTIONS and eq:
            out.append(f"{option}={os.path.abspath(os.path.expanduser(value))}")
        else:
            out.append(arg)
            take = arg in PATH_OPTIONS
    return out


def unit_text(graph: str, run_args: list[str], system: bool = False,
              description: str | None = None) -> str:
    graph = os.path.abspath(graph)
    exec_start = " ".join([servolink_executable(), "run", shlex.quote(graph)]
                          + [shlex.quote(a) for a in run_args])
    lines = ["[Unit]",
             f"Description={description or 'servolink: ' + os.path.basename(graph)}",
             "After=network.target", "",
             "[Service]", "Type=simple"]
    if system:
        lines += [f"User={getpass.getuser()}", "SupplementaryGroups=video dialout"]
    lines += [f"WorkingDirectory={os.path.dirname(graph)}",
              f"ExecStart={exec_start}",
              "Restart=on-failure", "RestartSec=2",
              "KillSignal=SIGINT",  # the run stops cleanly: sinks flushed, devices closed
              "TimeoutStopSec=10",
              "Environment=PYTHONUNBUFFERED=1", "",
              "[Install]", f"WantedBy={'multi-user.target' if system else 'default.target'}",
              ""]
    return "\n".join(lines)


def install_service(graph: str, output: str | None = None, name: str | None = None,
                    run_args: list[str] | None = None,
                    system: bool = False) -> tuple[str, list[str]]:
    """Write the unit; return its path and the systemctl commands that enable it."""
    if not os.path.isfile(graph):
        raise GraphError(f"graph file '{graph}' does not exist")
    run_args = list(run_args or [])
    if run_args and run_args[0] == "--":
        run_args = run_args[1:]
    unit = unit_name(graph, name)
    if output is None:
        folder = "/etc/systemd/system" if system else \
            os.path.join(os.path.expanduser("~"), ".config", "systemd", "user")
        output = os.path.join(folder, unit + ".service")
    text = unit_text(graph, absolute_paths(run_args), system=system)
    try:
        os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
        with open(output, "w") as handle:
            handle.write(text)
    except OSError as exc:
        raise GraphError(f"cannot write {output}: {exc.strerror}",
                         hint="give a writable file with -o (a system unit needs root: "
                              "write it elsewhere and sudo cp it)") from None
    ctl = "sudo systemctl" if system else "systemctl --user"
    commands = [f"{ctl} daemon-reload", f"{ctl} enable --now {unit}.service",
                f"{'sudo ' if system else ''}journalctl {'' if system else '--user '}"
                f"-u {unit}.service -f"]
    if not system:
        commands.append(f"sudo loginctl enable-linger {getpass.getuser()}  "
                        "# start at boot without a login")
    return output, commands
