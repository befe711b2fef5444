"""Regenerate schemas/ditch_v1_pb2.py from schemas/proto/ditch_v1.proto with protoc.

    .venv/bin/pip install -e '.[test]'               # brings grpcio-tools, which bundles protoc
    .venv/bin/python scripts/gen_schemas.py          # rewrite schemas/ditch_v1_pb2.py
    .venv/bin/python scripts/gen_schemas.py --check  # exit 1 if the committed file is stale

Run it after every edit of the .proto and commit both files: users install with pip only and
never run protoc, and tests/test_schemas.py fails while the committed module differs from
what this script produces.

Two choices make the output what readers of old logs expect:
- protoc compiles the file as `ditch/ditch_v1.proto` (a temporary include root holding it
  there), because that is the FileDescriptorProto name that the MCAP logs have always embedded
  and that Foxglove and mcap_protobuf decode with; the package stays what the .proto says.
- protoc derives the Python module name from that import name ("ditch.ditch_v1_pb2"), which
  does not exist; the one string literal that sets the classes' __module__ is rewritten to
  "schemas.ditch_v1_pb2", so that pickle and tracebacks find the classes where they live.

The output depends on protoc's version (it is written in the header and in the runtime version
check), which is why pyproject.toml pins grpcio-tools exactly; a new pin needs a regeneration.
"""
import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROTO = ROOT / "schemas" / "proto" / "ditch_v1.proto"
IMPORT_NAME = "ditch/ditch_v1.proto"
OUTPUT = ROOT / "schemas" / "ditch_v1_pb2.py"
MODULE = "schemas.ditch_v1_pb2"


def run_protoc(proto: Path, import_name: str, out_dir: Path, *extra: str) -> Path:
    """Compile `proto` as if it sat at `import_name` under the include root, Python code into
    out_dir (plus any extra protoc arguments, e.g. --descriptor_set_out); returns the path of
    the generated module. Raises RuntimeError with protoc's message when it refuses the file."""
    from grpc_tools import protoc  # a test dependency, not a runtime one
    with tempfile.TemporaryDirectory() as include:
        src = Path(include) / import_name
        src.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(proto, src)
        # protoc's own include dir holds google/protobuf/*.proto, for a .proto that imports them
        well_known = Path(protoc.__file__).parent / "_proto"
        cmd = [sys.executable, "-m", "grpc_tools.protoc", f"-I{include}", f"-I{well_known}",
               f"--python_out={out_dir}", *extra, import_name]
        r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"protoc failed on {proto} ({r.returncode}): {r.stderr.strip()}")
    return Path(out_dir) / (import_name.removesuffix(".proto") + "_pb2.py")


def generate() -> str:
    """The text of schemas/ditch_v1_pb2.py as protoc makes it from the .proto now."""
    with tempfile.TemporaryDirectory() as out:
        text = run_protoc(PROTO, IMPORT_NAME, Path(out)).read_text()
    protoc_module = repr(IMPORT_NAME.removesuffix(".proto").replace("/", ".") + "_pb2")
    # exactly one occurrence (the BuildTopDescriptorsAndMessages argument): if a protoc release
    # changes that, stop rather than commit classes whose __module__ cannot be imported
    if text.count(protoc_module) != 1:
        raise RuntimeError(f"expected {protoc_module} once in protoc's output, found "
                           f"{text.count(protoc_module)}: update {Path(__file__).name}")
    return text.replace(protoc_module, repr(MODULE))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 if the committed module differs from protoc's output")
    args = ap.parse_args(argv)
    text = generate()
    rel = OUTPUT.relative_to(ROOT) if OUTPUT.is_relative_to(ROOT) else OUTPUT
    if args.check:
        if not OUTPUT.exists() or OUTPUT.read_text() != text:
            print(f"{rel} is stale: run python scripts/gen_schemas.py and commit it", file=sys.stderr)
            return 1
        print(f"{rel} is up to date")
        return 0
    OUTPUT.write_text(text)
    print(f"wrote {rel} from {PROTO.name} (as {IMPORT_NAME})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
