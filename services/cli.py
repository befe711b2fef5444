"""The `ditch` command line. Argument parsing lives here only; each subcommand calls a library
function and turns its errors into one clear line and a non-zero exit code."""
import argparse
import json
import math
import sys
from pathlib import Path

from rotor import RotorModelError
from sph_engine.errors import StabilityError

from .scene import SceneError, builtin_scenes, describe, load_scene, scene_to_dict, to_toml

DEFAULT_SCENE = "heli-drop-calm"


def _cmd_scenes(args) -> int:
    for name, path in sorted(builtin_scenes().items()):
        scene = load_scene(name)
        print(f"{name:<18} {scene.dim}D  ~{scene.particle_estimate():>8,} particles  {scene.description}")
    return 0


def _cmd_scene_show(args) -> int:
    scene = load_scene(args.scene)
    print(describe(scene) + to_toml(scene_to_dict(scene)), end="")
    return 0


def parse_assignments(items, flag: str, dotted: bool = False) -> dict:
    """NAME=VALUE items of a repeatable flag -> dict; VALUE is read as TOML (0.1, "mdbc",
    [1, 2], true), a bare word as a string. dotted: NAME must be TABLE.KEY (scene keys)."""
    import tomllib
    out = {}
    for item in items or []:
        key, eq, text = (part.strip() for part in item.partition("="))
        if not eq or not key or (dotted and "." not in key):
            shape = "TABLE.KEY=VALUE, e.g. boundary.method=mdbc" if dotted else "NAME=VALUE"
            raise SceneError(f"{flag} {item!r}: expected {shape}")
        try:
            out[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = text  # a bare string
    return out


def _cmd_run(args) -> int:
    overrides = parse_assignments(args.set, "--set", dotted=True)
    if args.dp is not None:  # 0 is refused by the scene check (sph.dp must be positive)
        overrides["sph.dp"] = args.dp
    if args.end is not None:
        overrides["time.end"] = args.end
    _check_deadline("run", args.deadline)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise SceneError(f"run: --out {args.out}: exists and is not a folder")
    name = args.scene or DEFAULT_SCENE
    scene = load_scene(name, overrides)
    print(f"scene {scene.name}: {scene.dim}D, dp = {scene.sph.dp:g} m, "
          f"~{scene.particle_estimate():,} particles, to t = {scene.time.end:g} s")
    if scene.waves is not None:
        print(describe_waves(scene.waves))
    if args.in_process:
        from .assemble.inprocess import monitor_line, run_scene, summary
        print("components: sph (in-process fluid solver" + (", in-process bodies)" if scene.bodies else ")"))
        run = run_scene(scene)
        print(summary(run))
        print(monitor_line(*run.stats["monitors"]))
        for b in run.bodies[:len(scene.bodies)]:  # then a wave maker's paddle, if any
            print(f"body        x = {b.state.x.round(4).tolist()} m, v = {b.state.v.round(4).tolist()} m/s")
        return 0
    from .cosim.launcher import components_of, launch
    print(f"components: {', '.join(components_of(scene))} (separate processes over Zenoh)")
    res = launch(name, overrides, out_dir=args.out, deadline_s=args.deadline,
                 router=args.router or "", tls=args.tls, tls_dir=args.tls_dir or "")
    return _report(res)


def describe_waves(w) -> str:
    """One line on a scene's waves: the wave, its maker and stroke, the absorber."""
    if w.regular:
        wave = w.wave
        what = (f"H = {wave.height:.4g} m, T = {wave.period:.4g} s, L = {wave.length:.4g} m "
                f"(H/L = {wave.steepness:.3g}, kd = {wave.kd:.3g}"
                + (f"; WMO sea state {w.sea_state} at 1:{w.scale:g}" if w.sea_state else "") + ")")
        what += f", stroke {wave.stroke(w.maker):.4g} m" + (" + 2nd order" if w.order == 2 else "")
    else:
        what = f"stroke from {w.file}"
    absorb = {"damping": f"damping zone x = {w.damping[0]:.4g}-{w.damping[1]:.4g} m" if w.damping else "",
              "beach": f"beach from x = {w.beach[0]:.4g} m, slope {w.beach[1]:g}" if w.beach else "",
              "none": "no absorber"}[w.absorber]
    start = ", tank started with the wave in it" if w.start == "waves" else ""
    return f"waves: {w.maker} at x = {w.position:g} m, {what}; {absorb}{start}"


def _check_deadline(cmd: str, deadline: float) -> None:
    if not (math.isfinite(deadline) and deadline > 0):
        raise SceneError(f"{cmd}: --deadline must be a positive number of seconds, got {deadline}")


def _cmd_tls_init(args) -> int:
    from .cosim.auth import TLS_DIR_DAYS, init_tls_dir
    if args.listen and not args.listen.startswith("tls/"):
        raise SceneError(f"tls init: --listen {args.listen}: the router must listen on tls/..."
                         f" (its access control knows members by their certificates)")
    if not args.host:
        print("ditch: note: no --host: the router's certificate names only localhost and "
              "127.0.0.1, so only clients on its own host can verify it", file=sys.stderr)
    try:
        files = init_tls_dir(args.folder, args.host, args.listen)
    except (OSError, ValueError) as e:
        raise SceneError(f"tls init: {e}") from None
    where = Path(args.folder).resolve()
    port = (args.listen or "tls/0.0.0.0:7447").rsplit(":", 1)[-1]
    host = args.host[0] if args.host else "localhost"
    print(f"wrote {len(files)} files in {where} (keys and passwords 0600); certificates valid "
          f"for {TLS_DIR_DAYS} days")
    print(f"start your router with: zenohd -c {where / 'router.json5'}")
    print(f"then: ditch run SCENE --router tls/{host}:{port} --tls-dir {where}")
    return 0


def _cmd_resume(args) -> int:
    from .assemble.checkpoint import CheckpointError
    from .cosim.launcher import SCENE_FILE, components_of, launch, release, resume_plan
    _check_deadline("resume", args.deadline)
    if not Path(args.run_dir).is_dir():
        raise SceneError(f"resume: {args.run_dir}: no such run folder")
    try:
        plan = resume_plan(args.run_dir)
    except CheckpointError as e:
        raise SceneError(f"resume: {e}") from None
    try:
        scene_file = str((Path(args.run_dir) / SCENE_FILE).resolve())
        scene = load_scene(scene_file)
        print(f"scene {scene.name}: resuming {args.run_dir} at step {plan.step} "
              f"(t = {plan.sim_time:.6g} s of {scene.time.end:g} s) into {plan.segment}")
        print(f"components: {', '.join(components_of(scene))} (separate processes over Zenoh)")
        res = launch(scene_file, {}, deadline_s=args.deadline, resume=plan)
    finally:
        release(plan)
    return _report(res)


def _report(res) -> int:
    """The end of a `run` or `resume`: its summary, or why it failed, and the exit code."""
    if res.interrupted:  # SIGINT 130, SIGTERM 143: the launcher said so and stopped cleanly
        print(f"log: {res.log}", file=sys.stderr)
        return res.interrupted
    if not res.ok:
        print(f"ditch: run {'stopped' if res.unstable else 'failed'}: {res.message}", file=sys.stderr)
        print(f"log (readable up to the failure): {res.log}", file=sys.stderr)
        return 3 if res.unstable else 4
    print(res.message)
    if res.frames:
        print(f"frames      {res.frames[1]} particle frames in the log of {res.frames[0]} asked for")
    if res.final_state is not None:
        s = res.final_state
        print(f"body        step {s.step}, t = {s.sim_time:.4f} s, x = "
              f"[{s.position.x:.4f}, {s.position.y:.4f}, {s.position.z:.4f}] m, v = "
              f"[{s.velocity.x:.4f}, {s.velocity.y:.4f}, {s.velocity.z:.4f}] m/s")
    size = res.log.stat().st_size
    print(f"log         {res.log} ({size / 1e6:.2f} MB, {size / 1e6 / max(res.progress.get('sim_time', 0), 1e-9):.2f} MB "
          f"per simulated second); run wall time {res.wall_s:.1f} s")
    return 0


def _cmd_validate(args) -> int:
    from .validation.common import format_table
    from .validation.registry import cases, run_case
    if args.set and (args.all or args.stress):
        raise SceneError("validate: --set applies to one CASE, not to --all or --stress")
    if args.all:
        from .validation.sweep import plot, run_all, table, write_record
        res = run_all(budget_s=args.budget, quiet=True, stream=sys.stderr)
        write_record(res, args.record)
        if args.plot:
            plot(res, args.plot)
        print(json.dumps(res, default=float) if args.json else table(res))
        print(f"record: {args.record}" + (f"; plot: {args.plot}" if args.plot else ""), file=sys.stderr)
        return 0 if res["passed"] else 1
    if args.stress:
        from .validation.stress import run_all as stress_all, table as stress_table
        rows = stress_all()
        print(json.dumps(rows) if args.json else stress_table(rows))
        return 0 if all(r["outcome"] in ("stable", "stopped") for r in rows) else 1
    if not args.case:
        raise SceneError("validate: give a CASE, --all or --stress")
    reg = cases()
    if args.case not in reg:
        raise SceneError(f"validate: unknown case {args.case!r} (cases: {', '.join(reg)})")
    c = reg[args.case]
    for dp in args.dp or []:
        if not dp > 0:
            raise SceneError(f"validate: --dp must be positive, got {dp}")
    overrides = parse_assignments(args.set, "--set", dotted=True)
    if overrides and not c.takes_set:
        raise SceneError(f"validate: {c.name} runs no scene ({c.summary}); it takes no --set")
    if args.plot and not c.plots:
        with_plot = ", ".join(n for n, k in reg.items() if k.plots)
        raise SceneError(f"validate: --plot is available for {with_plot} (and --all), not {c.name}")
    result = run_case(c.name, args.dp, quiet=args.json, overrides=overrides or None, plot=args.plot)
    print(json.dumps(result) if args.json else format_table(result))
    return 0 if result["passed"] else 1


def _cmd_rotor_list(args) -> int:
    from rotor import available
    for name, (where, _) in sorted(available().items()):
        print(f"{name:<26} {where}")
    return 0




def _cmd_replay(args) -> int:
    from .logs.read import LogError
    from .logs.replay import replay_rotor, republish
    try:
        if args.rotor:
            if not args.out:
                raise SceneError("replay --rotor needs --out NEW.mcap")
            res = replay_rotor(args.log, args.rotor, parse_assignments(args.param, "--param"), args.out)
            print(f"replayed rotor {args.rotor} over {res['steps']} recorded body states -> {res['out']}")
            if res.get("controller_dropped"):
                print("the recorded [controller] was left out: this model takes no controls")
            if res["identical_to_recorded"] is not None:
                print(f"recorded rotor loads: {res['recorded_rotor_loads']}; new loads identical: "
                      f"{res['identical_to_recorded']}")
            return 0
        res = republish(args.log, rate=args.rate, start=args.start, loop=args.loop,
                        topics=args.topics, connect=args.connect or "")
        print(f"republished {res['published']} messages as run {res['run_id']} ({res['loops']} loop(s))")
        return 0
    except LogError as e:
        raise SceneError(str(e)) from None


def _cmd_info(args) -> int:
    from .logs.info import info
    from .logs.read import LogError
    try:
        print(info(args.log))
    except LogError as e:
        raise SceneError(str(e)) from None
    return 0


def _cmd_plot(args) -> int:
    from .logs.plot import plot
    from .logs.read import LogError
    try:
        files = plot(args.log, args.out)
    except (LogError, ValueError) as e:
        raise SceneError(str(e)) from None
    print("\n".join(str(f) for f in files))
    return 0


def _cmd_export(args) -> int:
    from .logs.export import export_csv, export_vtk
    from .logs.read import LogError
    if not (args.csv or args.vtk):
        raise SceneError("export: give --csv DIR and/or --vtk DIR")
    try:
        files = (export_csv(args.log, args.csv) if args.csv else []) + \
                (export_vtk(args.log, args.vtk) if args.vtk else [])
    except LogError as e:
        raise SceneError(str(e)) from None
    if not files:
        raise SceneError(f"export: {args.log}: nothing to export (no step channel or particle "
                         f"frame in the log)")
    print(f"{len(files)} files written")
    from .logs.read import scan
    sc = scan(args.log, topics=["/no-such-topic"])
    if not sc.complete:
        print(f"note: {args.log} is torn ({sc.lost}); exported every complete message before the cut")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ditch", description="ditchsim: helicopter ditching with SPH")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("scenes", help="list the built-in scenes").set_defaults(func=_cmd_scenes)
    sc = sub.add_parser("scene", help="scene tools")
    scsub = sc.add_subparsers(dest="scene_command", required=True)
    show = scsub.add_parser("show", help="print the resolved scene as TOML")
    show.add_argument("scene", help="built-in scene name or path to a TOML file")
    show.set_defaults(func=_cmd_scene_show)
    run = sub.add_parser("run", help="run a scene (default: %s)" % DEFAULT_SCENE)
    run.add_argument("scene", nargs="?", help="built-in scene name or TOML path")
    run.add_argument("--dp", type=float, help="override sph.dp [m]")
    run.add_argument("--end", type=float, help="override time.end [s]")
    run.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                     help="override any scene key, e.g. --set boundary.method=mdbc "
                          "--set sph.alpha=0.05 (repeatable; VALUE read as TOML)")
    run.add_argument("--in-process", action="store_true",
                     help="solve fluid and bodies in this process (no Zenoh, no log)")
    run.add_argument("--out", default="out", help="folder for the run's log (default: out/)")
    run.add_argument("--deadline", type=float, default=10.0,
                     help="abort when a step takes longer than this [s] (default 10)")
    run.add_argument("--router", help="connect every service to this Zenoh router endpoint, "
                                      "e.g. tcp/10.0.0.5:7447, instead of the launcher's own")
    run.add_argument("--tls", action="store_true",
                     help="every link of the run mutual TLS with certificates made for the run "
                          "(beside the per-service passwords and access control it always has)")
    run.add_argument("--tls-dir", help="with --router tls/HOST:PORT: the folder `ditch tls init` "
                                       "made (certificates and passwords of the components)")
    run.set_defaults(func=_cmd_run)
    tl = sub.add_parser("tls", help="security for a Zenoh router of yours (runs across hosts)")
    tlsub = tl.add_subparsers(dest="tls_command", required=True)
    ti = tlsub.add_parser("init", help="write a CA, certificates and passwords for every "
                                       "component, and router.json5 for zenohd")
    ti.add_argument("folder")
    ti.add_argument("--host", action="append", default=[],
                    help="a name or address the router is reached by (repeatable)")
    ti.add_argument("--listen", default="", help="the router's endpoint (default tls/0.0.0.0:7447)")
    ti.set_defaults(func=_cmd_tls_init)
    res = sub.add_parser("resume", help="continue a run from its newest checkpoint "
                                        "(after a crash, a kill or a stop)")
    res.add_argument("run_dir", help="the run's folder, e.g. out/heli-drop-calm-r1a2b3c4d")
    res.add_argument("--deadline", type=float, default=10.0,
                     help="abort when a step takes longer than this [s] (default 10)")
    res.set_defaults(func=_cmd_resume)
    rot = sub.add_parser("rotor", help="rotor models")
    rotsub = rot.add_subparsers(dest="rotor_command", required=True)
    rotsub.add_parser("list", help="the rotor models available and where each comes from") \
        .set_defaults(func=_cmd_rotor_list)
    rp = sub.add_parser("replay", help="republish a log on Zenoh, or re-run a rotor model on it")
    rp.add_argument("log")
    rp.add_argument("--rate", type=float, default=1.0, help="playback rate (0: as fast as possible)")
    rp.add_argument("--start", type=float, default=0.0, help="start this many seconds into the log")
    rp.add_argument("--loop", action="store_true")
    rp.add_argument("--topics", nargs="+", help="only keys containing one of these, e.g. body/state")
    rp.add_argument("--connect", help="Zenoh endpoint to publish to (default: listen on a free port)")
    rp.add_argument("--rotor", help="re-run this rotor model against the recorded body states")
    rp.add_argument("--param", action="append", help="rotor parameter NAME=VALUE (repeatable)")
    rp.add_argument("--out", help="the new log of --rotor")
    rp.set_defaults(func=_cmd_replay)
    inf = sub.add_parser("info", help="channels, counts, sim time span and scene of a log")
    inf.add_argument("log")
    inf.set_defaults(func=_cmd_info)
    pl = sub.add_parser("plot", help="PNG time histories of a log")
    pl.add_argument("log")
    pl.add_argument("--out", default="plots", help="folder for the PNGs (default plots/)")
    pl.set_defaults(func=_cmd_plot)
    ex = sub.add_parser("export", help="CSV of the step channels, VTK of the particle frames")
    ex.add_argument("log")
    ex.add_argument("--csv", help="folder for CSV files")
    ex.add_argument("--vtk", help="folder for VTK files")
    ex.set_defaults(func=_cmd_export)
    from .validation.registry import cases
    reg = cases()
    val = sub.add_parser(
        "validate", help="run a validation case against its reference",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="cases:\n" + "\n".join(f"  {n:<18} {c.summary}" for n, c in reg.items()))
    val.add_argument("case", nargs="?", help=" | ".join(reg))
    val.add_argument("--all", action="store_true", help="every case at three resolutions")
    val.add_argument("--stress", action="store_true",
                     help="stiff and extreme cases: stable, or stopped with a diagnostic")
    val.add_argument("--budget", type=float, help="with --all: a wall-time budget [s]")
    val.add_argument("--record", default="validation.json", help="with --all: the JSON record")
    val.add_argument("--dp", type=float, nargs="+", help="resolutions [m] (default: the case's)")
    val.add_argument("--json", action="store_true", help="print one JSON object")
    val.add_argument("--plot", help="write the figure to this PNG (" + ", ".join(
        n for n, c in reg.items() if c.plots) + ", or --all: error against wall time)")
    val.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                     help="run the case with this scene key changed, e.g. --set "
                          "boundary.method=mdbc (repeatable)")
    val.set_defaults(func=_cmd_validate)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SceneError as e:
        print(f"ditch: error: {e}", file=sys.stderr)
        return 2
    except StabilityError as e:
        print(f"ditch: run stopped: {e}", file=sys.stderr)
        return 3
    except RotorModelError as e:  # a rotor plugin that failed mid-run (in-process)
        print(f"ditch: run failed: {e}", file=sys.stderr)
        return 4
    except KeyboardInterrupt:
        print("ditch: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a signal the launcher turned into a stop, escaping a window
        from .cosim.launcher import Interrupted
        if isinstance(e, Interrupted):
            print(f"ditch: {e}", file=sys.stderr)
            return e.code
        raise


if __name__ == "__main__":
    sys.exit(main())
