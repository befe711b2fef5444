"""The `ditch` command line. Argument parsing lives here only; each subcommand calls a library
function and turns its errors into one clear line and a non-zero exit code."""
import argparse
import json
import sys

from sph_engine.solver import StabilityError

from .scene import SceneError, builtin_scenes, describe, load_scene, scene_to_dict, to_toml

DEFAULT_SCENE = "dam-break-2d"


def _cmd_scenes(args) -> int:
    for name, path in sorted(builtin_scenes().items()):
        scene = load_scene(name)
        print(f"{name:<18} {scene.dim}D  ~{scene.particle_estimate():>8,} particles  {scene.description}")
    return 0


def _cmd_scene_show(args) -> int:
    scene = load_scene(args.scene)
    print(describe(scene) + to_toml(scene_to_dict(scene)), end="")
    return 0


def _cmd_run(args) -> int:
    from .simulate import run_scene, summary
    overrides = {"sph.dp": args.dp} if args.dp else {}
    if args.end:
        overrides["time.end"] = args.end
    scene = load_scene(args.scene or DEFAULT_SCENE, overrides)
    print(f"scene {scene.name}: {scene.dim}D, dp = {scene.sph.dp:g} m, "
          f"~{scene.particle_estimate():,} particles, to t = {scene.time.end:g} s")
    print("components: sph (in-process fluid solver)")
    run = run_scene(scene)
    print(summary(run))
    return 0


def _cmd_validate(args) -> int:
    from .validate import _cases, format_table
    CASES = _cases()
    if args.case not in CASES:
        raise SceneError(f"validate: unknown case {args.case!r} (cases: {', '.join(CASES)})")
    for dp in args.dp or []:
        if not dp > 0:
            raise SceneError(f"validate: --dp must be positive, got {dp}")
    result = CASES[args.case](args.dp, quiet=args.json)
    print(json.dumps(result) if args.json else format_table(result))
    return 0 if result["passed"] else 1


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
    run.set_defaults(func=_cmd_run)
    val = sub.add_parser("validate", help="run a validation case against its reference")
    val.add_argument("case", help="hydrostatic | dam-break-2d | buoyancy-tables | "
                                  "floating-cube-2d | floating-cube-3d | cube-drop-2d")
    val.add_argument("--dp", type=float, nargs="+", help="resolutions [m] (default: the case's)")
    val.add_argument("--json", action="store_true", help="print one JSON object")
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
    except KeyboardInterrupt:
        print("ditch: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
