"""The `servolink` command: run, check, blocks, schema, draw, export-fmu, export-c, tune,
install-service, calibrate, sweep, fit.

Mistakes a user can make are printed as `file:line: block: what; what is accepted` with
exit status 2, never a traceback. A block failing while the model runs exits with 1.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from ..api.errors import GraphError
from ..build.changes import parse_assignments
from ..tuning.address import parse_tune
from ..api.text import counted
from ..api.sampletime import seconds

EXIT_USER_ERROR = 2
EXIT_RUN_ERROR = 1


def cmd_run(args: argparse.Namespace) -> int:
    from ..build.compiler import compile_file
    from ..run.scheduler import Simulator
    from ..run.signal_log import default_signals, write_log

    if args.steps is not None and args.duration is not None:
        raise GraphError("give --steps or --duration, not both")
    if args.steps is not None and args.steps < 0:
        raise GraphError(f"--steps {args.steps} is negative", hint="a number of ticks >= 0")
    if args.duration is not None and not (args.duration >= 0):
        raise GraphError(f"--duration {args.duration} is not a time >= 0")
    if args.token is not None and args.tune is None:
        raise GraphError("--token needs --tune [HOST:]PORT")
    if args.token_file is not None and args.tune is None:
        raise GraphError("--token-file needs --tune [HOST:]PORT")
    if args.token is not None and args.token_file is not None:
        raise GraphError("give --token or --token-file, not both")
    tune = parse_tune(args.tune) if args.tune is not None else None
    if tune is not None:
        from ..tuning import require_aiohttp
        require_aiohttp()
    if args.params:
        from ..tuning.params_file import load_params_file
    overrides = load_params_file(args.params) if args.params else {}
    overrides.update(parse_assignments(args.set))  # --set wins over --params
    if args.record or args.replay:  # the graph rewritten (runtime/recording.py)
        model, recording = _compile_recording(args, overrides)
    else:
        model, recording = compile_file(args.graph, overrides, args.target), None
    signals: list[str] = []
    if args.log:
        if not args.log.endswith((".npz", ".csv", ".mcap")):
            raise GraphError(f"--log {args.log}: unknown file kind",
                             hint="a file ending in .npz (any signals), .csv (scalars) or "
                                  ".mcap (Foxglove; images too, given in --signals)")
        if args.log.endswith(".mcap"):
            from ..run.mcap_log import require_mcap
            require_mcap()
        signals = [s.strip() for s in args.signals.split(",") if s.strip()] if args.signals \
            else default_signals(model)
    elif args.signals:
        raise GraphError("--signals needs --log FILE", hint="for example --log out/run.npz")
    if recording is not None:  # --record also logs every non-image signal
        signals = list(dict.fromkeys(signals + default_signals(model)))
    if args.tasking == "multi":
        if tune is not None:
            raise GraphError("--tune needs --tasking single (live tuning changes parameters "
                             "between two ticks of every rate group)")
        from ..run.multitask import MultiTaskSimulator
        sim: Any = MultiTaskSimulator(model, log=signals, threads=args.threads,
                                      realtime=args.mode == "realtime")
    else:
        sim = Simulator(model, log=signals, threads=args.threads)
    steps = args.steps
    if steps is None and args.duration is not None:
        steps = sim.steps_for(args.duration)
    stats = None
    try:
        if tune is not None:
            ran, stats = _run_tuned(sim, tune, args.token, steps, keep_series=bool(args.log),
                                    token_file=args.token_file)
        elif args.mode == "realtime":
            ran, stats = _run_realtime(sim, steps, keep_series=bool(args.log),
                                       follow=_follower(model, args.follow))
        else:
            ran = sim.run(steps=sim.steps_for(model.stop_time) if steps is None else steps)
    finally:  # a failed (or interrupted) run still leaves what it recorded
        if recording is not None:
            _finish_recording(recording, sim, model)
        if args.log:
            recorded = sim.recorded()
            if stats is not None:
                recorded.update(stats.recorded(sim.clock.time_of))
            from ..run.mcap_log import signal_descriptions
            write_log(args.log, recorded, signal_descriptions(model))
            print(f"logged {counted(len(recorded), 'signal')} to {args.log}", file=sys.stderr)
    end = sim.clock.time_of(max(ran - 1, 0))
    print(f"{model.name}: ran {counted(ran, 'tick')} of {seconds(model.base_period)} s "
          f"(t = 0 .. {end:g} s)", file=sys.stderr)
    return 0


def _follower(model: Any, path: str | None) -> Any:
    """--follow BLOCK: the block whose frames release the ticks (a camera)."""
    if path is None:
        return None
    from ..api.errors import suggest
    cb = model.by_path.get(path)
    if cb is None or not cb.block.overrides("wait_frame"):
        sources = [p for p, c in model.by_path.items() if c.block.overrides("wait_frame")]
        raise GraphError(f"--follow {path}: not a block that delivers frames",
                         hint=suggest(path, sources, "a camera block") if sources else
                         "the graph has no camera block (CameraSource, StereoCamera)")
    return cb.block.wait_frame


def _tick_stats(sim: Any, keep_series: bool) -> Any:
    """The statistics of a paced run (printed at its end; with --log, also logged)."""
    from ..run.pacing import TickStats

    stats = TickStats(sim, window=100_000)
    if keep_series:
        stats.keep_series()
    return stats


def _run_realtime(sim: Any, steps: int | None, keep_series: bool,
                  follow: Any = None) -> tuple[int, Any]:
    """Paced on the monotonic clock until stopped (SIGINT/SIGTERM) or `steps` ticks; the
    statistics are printed at the end (docs/realtime.md)."""
    from ..run.pacing import Runner

    stats = _tick_stats(sim, keep_series)
    sim.monitor = stats.record
    if hasattr(sim, "on_overrun"):  # --tasking multi: a slower task's skipped releases
        sim.on_overrun = stats.subrate_overrun
    runner = Runner(sim, stats, steps=steps, follow=follow)
    try:
        ran = runner.run()
    finally:
        print(stats.summary(), file=sys.stderr)
    if getattr(runner, "interrupted", None):
        print(f"stopped by signal {runner.interrupted}", file=sys.stderr)
    return ran, stats


def _compile_recording(args: argparse.Namespace, overrides: dict[str, Any]) -> tuple[Any, Any]:
    """--record DIR inserts recorder taps, --replay DIR swaps the recorded sources for
    Replay blocks; both rewrite the flattened graph before it is compiled."""
    from . import recording
    from ..build.compiler import compile_flat
    from ..build.flatten import flatten

    if args.record and args.replay:
        raise GraphError("give --record or --replay, not both",
                         hint="replay into a new recording is not supported")
    flat = flatten(args.graph, overrides, args.target)
    if args.replay:
        recording.replay(flat, args.replay)
        return compile_flat(flat), None
    session = recording.Recording(args.record, args.graph)
    session.insert(flat)
    return compile_flat(flat), session


def _finish_recording(session: Any, sim: Any, model: Any) -> None:
    import os

    from .recording import SIGNALS
    from ..run.signal_log import default_signals, write_log

    keep = set(default_signals(model))
    write_log(os.path.join(session.folder, SIGNALS),
              {k: v for k, v in sim.recorded().items() if k in keep})
    session.finish(model.base_period, sim.next_tick)
    print(f"recorded {counted(sim.next_tick, 'tick')} of {', '.join(session.taps)} and "
          f"{counted(len(keep), 'signal')} to {session.folder}", file=sys.stderr)


def _tune_token(token: str | None, token_file: str | None) -> tuple[str | None, str]:
    """The server's token and where it came from: --token, else $SERVOLINK_TOKEN, else
    --token-file (read when it exists; else a new random token written there, mode 0600),
    else None (the server makes one when its host is not loopback)."""
    import secrets

    if token is not None:
        return token, "given with --token"
    if os.environ.get("SERVOLINK_TOKEN"):
        return os.environ["SERVOLINK_TOKEN"], "from $SERVOLINK_TOKEN"
    if token_file is None:
        return None, "generated"
    path = os.path.abspath(os.path.expanduser(token_file))
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read().strip()
        if not text:
            raise GraphError(f"--token-file {token_file}: the file is empty",
                             hint="delete it to have a token generated there")
        return text, f"in {path}"
    except FileNotFoundError:
        pass
    except OSError as exc:
        raise GraphError(f"--token-file {token_file}: cannot read it: {exc.strerror}") from None
    text = secrets.token_urlsafe(24)
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text + "\n")
    except OSError as exc:
        raise GraphError(f"--token-file {token_file}: cannot write it: {exc.strerror}",
                         hint="a file in a folder you can write") from None
    return text, f"generated, written to {path} (mode 0600)"


class _DashboardEditor:
    """The graph editor behind the dashboard's Edit link (/edit, docs/editor.md)."""

    def __init__(self, graph_file: str, host: str):
        self.graph_file, self.host, self.editor = graph_file, host, None

    def add_routes(self, app: Any, gate: Any) -> None:
        from ..editor.server import Editor, add_routes

        self.editor = Editor(self.graph_file, gate, self.host)
        add_routes(app, self.editor)

    def close(self) -> None:  # the runs started from it
        if self.editor is not None:
            self.editor.close()


def _run_tuned(sim: Any, tune: tuple[str, int], token: str | None, steps: int | None,
               keep_series: bool, token_file: str | None = None) -> tuple[int, Any]:
    """Run paced in real time with the tuning server until stopped (or `steps` ticks);
    the statistics are printed at the end, as with --mode realtime.

    The token goes into the printed address only when standard error is a terminal: under
    a service manager it would land in the journal (docs/tuning-api.md, Security)."""
    from ..run.pacing import Runner
    from ..tuning.server import TuningServer
    from . import span_record

    token, source = _tune_token(token, token_file)
    stats = _tick_stats(sim, keep_series)
    runner = Runner(sim, stats, steps=steps)
    host, port = tune
    editor = _DashboardEditor(sim.model.file, host)
    try:
        server = TuningServer(sim, runner, host=host, port=port, token=token,
                              more_routes=editor.add_routes,
                              recorder=span_record.SpanRecorder).start()
    except OSError as exc:
        raise GraphError(f"--tune {host}:{port}: cannot listen: {exc.strerror or exc}",
                         hint="choose another port, or 0 for any free one") from None
    url = server.url
    if server.token and not sys.stderr.isatty():
        url = url.split("?", 1)[0]
        if source == "generated":
            source = ("generated, not shown: standard error is not a terminal; give "
                      "--token-file PATH or $SERVOLINK_TOKEN to know it")
        url += f"  (a token is required: {source}; the address with ?token=T opens the " \
               "dashboard)"
    print(f"tuning server: {url}  (Ctrl-C stops the run)", file=sys.stderr)
    try:
        return runner.run(), stats
    finally:
        server.close()
        editor.close()
        print(stats.summary(), file=sys.stderr)


def cmd_install_service(args: argparse.Namespace) -> int:
    import shlex

    from .service import install_service

    try:
        run_args = shlex.split(args.run_args)
    except ValueError as exc:  # an unclosed quote
        raise GraphError(f"--run-args {args.run_args!r}: {exc}",
                         hint="one string of `servolink run` options, quoted as in a "
                              "shell") from None
    path, commands = install_service(args.graph, output=args.output, name=args.name,
                                     run_args=run_args, system=args.system,
                                     output_dir=args.output_dir, run_parser=args.run_parser)
    print(f"wrote {path}", file=sys.stderr)
    workdir = os.path.abspath(os.path.expanduser(args.output_dir or os.getcwd()))
    print(f"the service runs in {workdir}: the graph's relative output files (out/...) "
          "land there", file=sys.stderr)
    print("\n".join(commands))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from ..build.compiler import compile_file
    from .report import describe

    model = compile_file(args.graph, parse_assignments(args.set), args.target)
    print(describe(model))
    return 0


def cmd_blocks(args: argparse.Namespace) -> int:
    from ..api import registry
    from .reference import block_reference, block_summary

    if args.type:
        print(block_reference(registry.get(args.type)))
    else:
        print(block_summary(registry.all_blocks()))
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from .reference import json_schema

    text = json.dumps(json_schema(), indent=2)
    if args.output:
        with open(args.output, "w") as handle:
            handle.write(text + "\n")
    else:
        print(text)
    return 0


def cmd_draw(args: argparse.Namespace) -> int:
    from ..build.compiler import compile_file
    from .draw import render, to_dot

    model = compile_file(args.graph, parse_assignments(args.set), args.target)
    dot = to_dot(model)
    out = args.output or os.path.splitext(os.path.basename(args.graph))[0] + ".dot"
    if out.endswith(".dot"):
        with open(out, "w") as handle:
            handle.write(dot)
    else:
        render(dot, out)
    print(f"wrote {out}", file=sys.stderr)
    return 0


def cmd_export_fmu(args: argparse.Namespace) -> int:
    from servolink.codegen.fmi import export_fmu
    from servolink.codegen.fmi.package import host_platform

    out = export_fmu(args.graph, args.subsystem, args.output, fmi=args.fmi,
                     sources_only=args.sources_only, sets=parse_assignments(args.set),
                     platforms=args.platform)
    also = "".join(f", also {p}" for p in dict.fromkeys(args.platform)
                   if p != host_platform(3))
    print(f"wrote {out} (FMI {args.fmi}.0 co-simulation"
          f"{', sources only' if args.sources_only else also})", file=sys.stderr)
    return 0


def cmd_export_c(args: argparse.Namespace) -> int:
    from servolink.codegen.fmi import export_c

    files = export_c(args.graph, args.subsystem, args.output, sets=parse_assignments(args.set))
    print(f"wrote {len(files)} files to {args.output} (build: make -C {args.output})",
          file=sys.stderr)
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .calibrate import run_command

    return run_command(args)


def add_calibrate_parser(sub: Any, func: Any) -> Any:
    """`servolink calibrate`'s options, here so that building the parser does not import
    runtime/app/calibrate.py (and cv2): the command imports it when it runs. The target
    hint and distortion models come from calibrate_choices.py, which calibrate.py uses."""
    from .calibrate_choices import DISTORTION_MODELS, TARGET_HINT

    p = sub.add_parser("calibrate", help="calibrate a camera or a stereo pair from views of "
                                         "a target (docs/calibration.md)")
    p.add_argument("--target", required=True,
                   help="the board: " + TARGET_HINT)
    p.add_argument("--left", metavar="DIR", help="the (left) camera's images")
    p.add_argument("--right", metavar="DIR",
                   help="the right camera's images: a stereo calibration; files pair by "
                        "name (left/img01.png with right/img01.png, left_0001.png with "
                        "right_0001.png; DIR may be --left's folder)")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="the calibration file (coverage pictures are written next to it)")
    p.add_argument("--format", choices=["opencv-yaml", "opencv-xml", "ros"],
                   help="the file's format (default: from the name, .xml is opencv-xml); "
                        "ros with --right writes FILE_left.yaml and FILE_right.yaml")
    p.add_argument("--distortion", default="plumb_bob", choices=list(DISTORTION_MODELS),
                   help="the lens model fitted: none, radial2 (k1, k2, p1, p2), plumb_bob "
                        "(k1, k2, p1, p2, k3; default), rational (k1..k6, p1, p2)")
    p.add_argument("--refine", default="fixed", choices=["fixed", "joint"],
                   help="stereo: fixed (each camera calibrated alone, then R, T with "
                        "CALIB_FIX_INTRINSIC; default) or joint (intrinsics refined with "
                        "the pair, CALIB_USE_INTRINSIC_GUESS)")
    p.add_argument("--alpha", type=float, default=0.0,
                   help="stereo: the rectification's scaling written to the file (0: only "
                        "valid pixels, 1: every pixel kept)")
    p.add_argument("--name", help="the camera's name in the file")
    p.add_argument("--graph", metavar="GRAPH",
                   help="capture views from a running graph's cameras instead of folders")
    p.add_argument("--cameras", metavar="CAMS",
                   help="with --graph: a camera block (StereoCamera rig) or one or two "
                        "image signals block.port,block.port")
    p.add_argument("--every", metavar="TIME", help="with --graph: a view every TIME (2s)")
    p.add_argument("--on-key", action="store_true",
                   help="with --graph: a view on each Enter; q then Enter ends")
    p.add_argument("--views", type=int, default=20, help="with --graph: views to keep "
                                                         "(default 20)")
    p.add_argument("--max-ticks", type=int, help="with --graph: stop after this many ticks")
    p.add_argument("--mode", choices=["auto", "realtime", "simulation"], default="auto",
                   help="with --graph: pace ticks on the clock (realtime), or not "
                        "(simulation); auto: realtime when the graph has a camera device")
    p.add_argument("--save", metavar="DIR",
                   help="with --graph: where the kept views go (default: views/ next to "
                        "the output)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="with --graph: override a parameter (repeatable)")
    p.set_defaults(func=func)
    return p


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import run_command

    return run_command(args)


def cmd_fit(args: argparse.Namespace) -> int:
    from .fit import run_command

    return run_command(args)


def cmd_edit(args: argparse.Namespace) -> int:
    from ..tuning import require_aiohttp

    require_aiohttp()
    from ..editor.server import serve

    host, port = parse_tune(args.port)
    serve(args.graph, host, port)
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from ..tuning.client import run

    return run(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="servolink", description="Model-based design for vision-guided robots.")
    sub = parser.add_subparsers(dest="command", required=True)

    def graph_command(name: str, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text)
        p.add_argument("graph", help="the graph file (YAML)")
        p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="override a parameter before the build: block.param or a "
                            "workspace name (repeatable)")
        return p

    def with_target(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
        p.add_argument("--target", metavar="FILE",
                       help="a target profile binding blocks to hardware (targets/pi.yaml: "
                            "the rig as StereoCamera, a servo board); docs/graph-format.md")
        return p

    run = with_target(graph_command("run", "simulate a graph"))
    run.add_argument("--steps", type=int, help="number of base ticks to run")
    run.add_argument("--duration", type=float,
                     help="simulated seconds to run (end time included; default the graph's "
                          "stop_time, 10 s unless it says; with --tune or --mode realtime "
                          "until stopped)")
    run.add_argument("--log", help="record signals to FILE.npz, FILE.csv or FILE.mcap "
                                   "(Foxglove: numeric signals with units, images as JPEG)")
    run.add_argument("--signals", help="comma-separated signals to log (default: every "
                                       "non-image signal)")
    run.add_argument("--threads", type=int, help="run independent subsystems of a rate "
                                                 "group concurrently (default: the graph's "
                                                 "'threads:', else 1)")
    run.add_argument("--params", metavar="FILE",
                     help="a YAML mapping of parameter names to values (a saved tuning set), "
                          "applied before the build like --set")
    run.add_argument("--tune", metavar="[HOST:]PORT",
                     help="serve the live-tuning API and dashboard (docs/tuning-api.md) and "
                          "run paced in real time until stopped; host default 127.0.0.1")
    run.add_argument("--mode", choices=["simulation", "realtime"], default="simulation",
                     help="simulation: as fast as possible (default); realtime: ticks paced "
                          "on the monotonic clock until stopped or --steps/--duration, "
                          "overruns counted and late releases skipped, statistics printed "
                          "at the end (docs/realtime.md)")
    run.add_argument("--follow", metavar="BLOCK",
                     help="with --mode realtime: a camera block whose frames release the "
                          "ticks (an externally paced rate)")
    run.add_argument("--tasking", choices=["single", "multi"], default="single",
                     help="single: every rate group in one thread (default); multi: each "
                          "rate group in its own thread, rate transitions double-buffered, "
                          "same logged values (docs/realtime.md)")
    run.add_argument("--token", help="the token --tune requires (default: "
                                     "$SERVOLINK_TOKEN, else --token-file, else generated "
                                     "when the host is not loopback); visible to every user "
                                     "in ps: prefer $SERVOLINK_TOKEN or --token-file")
    run.add_argument("--token-file", metavar="PATH",
                     help="with --tune: read the token from PATH, or, when PATH does not "
                          "exist, write a generated one there (mode 0600)")
    run.add_argument("--record", metavar="DIR",
                     help="record the image sources' frames (lossless PNG), their timestamps "
                          "and the non-image signals to DIR, for --replay (docs/raspberry-pi.md)")
    run.add_argument("--replay", metavar="DIR",
                     help="play a recording back: each recorded source is replaced by a Replay "
                          "block, tick for tick; the run ends with the recording")
    run.set_defaults(func=cmd_run)
    service = sub.add_parser("install-service",
                             help="write a systemd unit that runs a graph at boot "
                                  "(docs/raspberry-pi.md)")
    service.add_argument("graph", help="the graph file (YAML)")
    service.add_argument("-o", "--output", metavar="FILE",
                         help="the unit file (default: ~/.config/systemd/user/NAME.service)")
    service.add_argument("--name", help="the unit name (default: servolink-GRAPH)")
    service.add_argument("--system", action="store_true",
                         help="a system unit (for /etc/systemd/system, with User=) instead "
                              "of a user unit")
    service.add_argument("--run-args", default="", metavar="'OPTIONS'",
                         help="options for `servolink run`, one string, for example "
                              "--run-args='--mode realtime --duration 3600' (checked "
                              "like run's own)")
    service.add_argument("--output-dir", metavar="DIR",
                         help="the unit's working folder, where the graph's relative "
                              "output files (out/...) and relative --log/--record paths "
                              "land (default: the current folder; created if missing)")
    service.set_defaults(func=cmd_install_service, run_parser=run)
    check = with_target(graph_command("check", "compile a graph; print rates, order, "
                                               "transitions and tunable parameters"))
    check.set_defaults(func=cmd_check)
    draw = with_target(graph_command("draw", "draw the flattened graph (DOT; SVG/PNG with "
                                             "graphviz)"))
    draw.add_argument("-o", "--output", help="FILE.dot, FILE.svg or FILE.png")
    draw.set_defaults(func=cmd_draw)
    fmu = graph_command("export-fmu", "export a subsystem as an FMU (co-simulation)")
    fmu.add_argument("--subsystem", required=True, metavar="NAME",
                     help="the subsystem instance to export")
    fmu.add_argument("-o", "--output", help="the FMU file (default: NAME.fmu)")
    fmu.add_argument("--fmi", type=int, choices=[2, 3], default=2, help="FMI version")
    fmu.add_argument("--sources-only", action="store_true",
                     help="no binary: sources for `fmpy compile` on the target")
    fmu.add_argument("--platform", action="append", default=[], metavar="PLATFORM",
                     help="also build the binary for PLATFORM, an FMI 3 platform tuple "
                          "(aarch64-linux: a Raspberry Pi's 64-bit OS; x86_64-linux), "
                          "with Debian's cross compiler (aarch64-linux: apt-get install "
                          "gcc-aarch64-linux-gnu); repeatable; this machine's binary is "
                          "always built. Folders: FMI 3 binaries/PLATFORM/, FMI 2 "
                          "binaries/linux64/ (x86_64) or binaries/aarch64-linux/")
    fmu.set_defaults(func=cmd_export_fmu)
    export = graph_command("export-c", "write a subsystem's C model code and an example main")
    export.add_argument("--subsystem", required=True, metavar="NAME",
                        help="the subsystem instance to export")
    export.add_argument("-o", "--output", required=True, metavar="DIR", help="the folder")
    export.set_defaults(func=cmd_export_c)
    edit = sub.add_parser("edit", help="edit a graph in the browser (docs/editor.md)")
    edit.add_argument("graph", help="the graph file (a new file starts empty)")
    edit.add_argument("--port", default="127.0.0.1:8766", metavar="[HOST:]PORT",
                      help="where the editor's page is served (default 127.0.0.1:8766)")
    edit.set_defaults(func=cmd_edit)
    blocks = sub.add_parser("blocks", help="the block library reference")
    blocks.add_argument("type", nargs="?", help="one block type")
    blocks.set_defaults(func=cmd_blocks)
    schema = sub.add_parser("schema", help="JSON Schema of the graph format, for editors")
    schema.add_argument("-o", "--output", help="write to FILE instead of standard output")
    schema.set_defaults(func=cmd_schema)
    add_calibrate_parser(sub, cmd_calibrate)  # servolink calibrate (docs/calibration.md)
    from .sweep import add_parser as add_sweep_parser

    add_sweep_parser(sub, cmd_sweep)  # servolink sweep (docs/sweeps.md)
    from .fit import add_parser as add_fit_parser

    add_fit_parser(sub, cmd_fit)  # servolink fit (docs/fit.md)
    from ..tuning.client import add_parser as add_tune_parser

    add_tune_parser(sub, cmd_tune)  # servolink tune URL list | get | set | watch
    return parser


def main(argv: list[str] | None = None) -> int:
    from ..run.scheduler import RunError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its usage message
        return EXIT_USER_ERROR if exc.code else 0
    try:
        return args.func(args)
    except GraphError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except RunError as exc:
        print(f"run failed: {exc}", file=sys.stderr)
        return EXIT_RUN_ERROR
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
