"""`servolink install-service GRAPH`: a systemd unit that runs a graph at boot.

The unit runs the servolink of the current interpreter (so the venv it was installed in),
restarting on failure, in its output folder (`--output-dir`, default the folder
install-service was typed in, as for an interactive `servolink run` there): the graph's
relative output files (out/...) and relative --log/--record paths land there. A user unit
(the default) goes to ~/.config/systemd/user/; `--system` writes a system unit with User=
for /etc/systemd/system (written where -o says: installing it there needs root). The unit
is named after its file; the options for `servolink run` are checked with run's own
parser before they go into ExecStart.

A token never goes on the unit's command line (ExecStart is readable by every user, and
so is the process's command line in ps): `--token T` in --run-args is refused, and a
--tune off loopback gets `--token-file ~/.config/servolink/NAME.token`, which the first
start writes (mode 0600) and later starts read (docs/raspberry-pi.md).
"""
from __future__ import annotations

import argparse
import copy
import getpass
import os
import re
import shlex
import sys

from ..api.errors import GraphError
from ..tuning.address import is_loopback, parse_tune


def servolink_executable() -> str:
    """The `servolink` script beside the running interpreter (the venv's), else `python -m`."""
    script = os.path.join(os.path.dirname(sys.executable), "servolink")
    if os.path.isfile(script) and os.access(script, os.X_OK):
        return script
    return f"{sys.executable} -m servolink.runtime.app.cli"


def unit_name(graph: str, name: str | None, output: str | None = None) -> str:
    """--name, else -o's file name (systemd names a unit after its file), else
    servolink-GRAPH."""
    if output is not None:
        base = os.path.basename(output)
        if not base.endswith(".service"):
            raise GraphError(f"-o {output}: a unit file's name ends in .service",
                             hint="systemd names a unit after its file, for example "
                                  "-o servolink-robot.service")
        if name is not None and name.removesuffix(".service") != base[:-len(".service")]:
            raise GraphError(f"--name {name} and -o {output} name two different units",
                             hint="systemd names a unit after its file: give one of them")
        name = base[:-len(".service")]
    if name is None:
        stem = os.path.splitext(os.path.basename(graph))[0]
        name = "servolink-" + re.sub(r"[^A-Za-z0-9_.-]", "-", stem)
    name = name.removesuffix(".service")
    if not re.fullmatch(r"[A-Za-z0-9_.@-]+", name):
        raise GraphError(f"--name {name!r} is not a systemd unit name",
                         hint="letters, digits and _ . - @ only")
    return name


# `servolink run` options that name a file or folder, made absolute in ExecStart: the
# inputs from the folder install-service was typed in, the outputs from the unit's output
# folder (its WorkingDirectory)
INPUT_OPTIONS = ("--target", "--params", "--replay")
OUTPUT_OPTIONS = ("--log", "--record", "--token-file")
PATH_OPTIONS = INPUT_OPTIONS + OUTPUT_OPTIONS


def absolute_paths(run_args: list[str], output_dir: str | None = None) -> list[str]:
    """`run_args` with the values of PATH_OPTIONS absolute: INPUT_OPTIONS from the current
    folder, OUTPUT_OPTIONS from output_dir (default the current folder)."""
    def absolute(option: str, value: str) -> str:
        base = output_dir if option in OUTPUT_OPTIONS and output_dir else os.getcwd()
        full = os.path.abspath(os.path.join(base, os.path.expanduser(value)))
        if option in INPUT_OPTIONS and not os.path.exists(full):
            raise GraphError(f"--run-args: {option} {value}: no such file or folder ({full})",
                             hint="relative paths are from the folder install-service runs "
                                  "in")
        return full

    out, take = [], None
    for arg in run_args:
        if take:
            out.append(absolute(take, arg))
            take = None
            continue
        option, eq, value = arg.partition("=")
        if option in PATH_OPTIONS and eq:
            out.append(f"{option}={absolute(option, value)}")
        else:
            out.append(arg)
            take = arg if arg in PATH_OPTIONS else None
    return out


def check_run_args(run_parser: argparse.ArgumentParser, graph: str,
                   run_args: list[str]) -> None:
    """Parse `servolink run GRAPH RUN_ARGS` with run's own parser; a GraphError naming the
    bad argument (argparse's own words) instead of a unit that fails at every start."""
    hint = ("options of `servolink run` (servolink run --help), for example "
            "--run-args='--mode realtime --duration 3600'")

    def refuse(message: str) -> None:
        raise GraphError(f"--run-args: {message}", hint=hint)

    for arg in run_args:
        if arg in ("-h", "--help"):
            refuse(f"{arg} asks for help; it is not an option for a run")
    probe = copy.copy(run_parser)  # the same options; its errors raised, not printed
    probe.error = refuse  # type: ignore[method-assign]
    probe.parse_args([graph, *run_args])


def option_value(run_args: list[str], option: str) -> str | None:
    """The value of `option` in run_args (`--opt V` or `--opt=V`), or None."""
    for i, arg in enumerate(run_args):
        if arg == option and i + 1 < len(run_args):
            return run_args[i + 1]
        if arg.startswith(option + "="):
            return arg[len(option) + 1:]
    return None


def token_file_for(run_args: list[str], unit: str) -> tuple[list[str], str | None]:
    """run_args with a --token-file for a --tune off loopback, and the token file's path
    (None when the run needs no token file). --token is refused: ExecStart is public."""

    if option_value(run_args, "--token") is not None:
        raise GraphError("--run-args: --token would put the token in the unit's command "
                         "line, which every user can read (systemctl show, ps)",
                         hint="use --token-file PATH (the default for a --tune off "
                              "loopback), or Environment=SERVOLINK_TOKEN=... in a drop-in "
                              "only root can read (systemctl edit)")
    tune = option_value(run_args, "--tune")
    given = option_value(run_args, "--token-file")
    if given is not None:
        return run_args, given
    if tune is None or is_loopback(parse_tune(tune)[0]):
        return run_args, None
    path = os.path.join(os.path.expanduser("~"), ".config", "servolink", unit + ".token")
    return run_args + ["--token-file", path], path


def unit_text(graph: str, run_args: list[str], system: bool = False,
              description: str | None = None, output_dir: str | None = None) -> str:
    graph = os.path.abspath(graph)
    output_dir = os.path.abspath(output_dir or os.getcwd())
    exec_start = " ".join([servolink_executable(), "run", shlex.quote(graph)]
                          + [shlex.quote(a) for a in run_args])
    lines = ["[Unit]",
             f"Description={description or 'servolink: ' + os.path.basename(graph)}",
             "After=network.target", "",
             "[Service]", "Type=simple"]
    if system:
        lines += [f"User={getpass.getuser()}", "SupplementaryGroups=video dialout"]
    lines += [f"WorkingDirectory={output_dir}",  # where out/ and relative outputs go
              f"ExecStart={exec_start}",
              "Restart=on-failure", "RestartSec=2",
              "KillSignal=SIGINT",  # the run stops cleanly: sinks flushed, devices closed
              "TimeoutStopSec=10",
              "Environment=PYTHONUNBUFFERED=1", "",
              "[Install]", f"WantedBy={'multi-user.target' if system else 'default.target'}",
              ""]
    return "\n".join(lines)


def install_service(graph: str, output: str | None = None, name: str | None = None,
                    run_args: list[str] | None = None, system: bool = False,
                    output_dir: str | None = None,
                    run_parser: argparse.ArgumentParser | None = None
                    ) -> tuple[str, list[str]]:
    """Write the unit; return its path and the commands that install and enable it.

    `output_dir` (default: the current folder) is the unit's WorkingDirectory, created if
    missing; `run_parser`, when given, checks `run_args` first (check_run_args)."""
    if not os.path.isfile(graph):
        raise GraphError(f"graph file '{graph}' does not exist")
    run_args = list(run_args or [])
    if run_args and run_args[0] == "--":
        run_args = run_args[1:]
    if run_parser is not None:
        check_run_args(run_parser, graph, run_args)
    unit = unit_name(graph, name, output)
    run_args, token_file = token_file_for(run_args, unit)
    folder = "/etc/systemd/system" if system else \
        os.path.join(os.path.expanduser("~"), ".config", "systemd", "user")
    if output is None:
        output = os.path.join(folder, unit + ".service")
    output_dir = os.path.abspath(os.path.expanduser(output_dir or os.getcwd()))
    text = unit_text(graph, absolute_paths(run_args, output_dir), system=system,
                     output_dir=output_dir)
    try:
        os.makedirs(output_dir, exist_ok=True)
    except OSError as exc:
        raise GraphError(f"cannot make the output folder {output_dir}: {exc.strerror}",
                         hint="give a writable folder with --output-dir") from None
    try:
        os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
        with open(output, "w") as handle:
            handle.write(text)
    except OSError as exc:
        raise GraphError(f"cannot write {output}: {exc.strerror}",
                         hint="give a writable file with -o (a system unit needs root: "
                              "write it elsewhere and sudo cp it)") from None
    ctl = "sudo systemctl" if system else "systemctl --user"
    commands = []
    if os.path.dirname(os.path.abspath(output)) != folder:  # -o elsewhere: copy it there
        target = shlex.quote(os.path.join(folder, unit + ".service"))
        commands.append(f"sudo cp {shlex.quote(os.path.abspath(output))} {target}" if system
                        else f"mkdir -p {shlex.quote(folder)} && cp "
                             f"{shlex.quote(os.path.abspath(output))} {target}")
    commands += [f"{ctl} daemon-reload", f"{ctl} enable --now {unit}.service",
                 f"{'sudo ' if system else ''}journalctl {'' if system else '--user '}"
                 f"-u {unit}.service -f"]
    if not system:
        commands.append(f"sudo loginctl enable-linger {getpass.getuser()}  "
                        "# start at boot without a login")
    if token_file is not None:
        path = os.path.abspath(os.path.join(output_dir, os.path.expanduser(token_file)))
        commands.append(f"cat {shlex.quote(path)}  # the tuning token (written at the first "
                        "start, mode 0600): open the dashboard as http://HOST:PORT/?token=T")
    return output, commands
