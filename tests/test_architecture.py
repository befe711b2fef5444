"""The import rules of the house (README, "The services"), checked on the source: imports flow
scene -> assemble -> cosim -> logs / validation -> cli, the physics packages never import
services/ (nor the engine schemas/, zenoh or mcap), there is no import cycle, and the body and
rotor services run without loading the SPH engine."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sph_engine", "rigid_body", "rotor", "schemas", "services")
# services sub-packages by layer: a module may import its own sub-package and lower layers only
LAYERS = {"scene": 0, "assemble": 1, "cosim": 2, "logs": 3, "validation": 3, "cli": 4}
FORBIDDEN = {
    "sph_engine": ("services", "schemas", "zenoh", "mcap"),
    "rigid_body": ("services", "schemas", "sph_engine", "zenoh", "mcap"),
    "rotor": ("services", "sph_engine", "zenoh", "mcap"),
    "schemas": ("services", "sph_engine", "rigid_body", "rotor"),
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path):
    """(imported module, line) for every import in the file, top level or inside functions;
    relative imports resolved."""
    mod = module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield target, node.lineno
            for a in node.names:  # `from . import keys` imports a module
                yield f"{target}.{a.name}", node.lineno


def project_files():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


def project_modules():
    return {module_name(p) for p in project_files()}


def layer(mod: str):
    parts = mod.split(".")
    if parts[0] != "services" or len(parts) < 2:
        return None
    return parts[1]


def test_physics_packages_and_schemas_import_only_what_they_may():
    bad = []
    for path in project_files():
        top = module_name(path).split(".")[0]
        for target, line in imports_of(path):
            if target.split(".")[0] in FORBIDDEN.get(top, ()):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {target}")
    assert not bad, "\n".join(bad)


def test_services_imports_flow_one_way():
    bad = []
    for path in (ROOT / "services").rglob("*.py"):
        me = layer(module_name(path))
        if me is None:
            continue
        for target, line in imports_of(path):
            other = layer(target)
            if other is None or other == me or other not in LAYERS:
                continue
            if LAYERS[other] >= LAYERS[me]:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {me} imports {target} "
                           f"({other} is not below {me})")
    assert not bad, "\n".join(bad)


def test_the_layer_check_sees_a_violation(tmp_path):
    """The check itself can fail: a scene module importing cosim is caught."""
    f = ROOT / "services" / "scene" / "_probe_violation.py"
    f.write_text("from ..cosim import keys\n")
    try:
        with pytest.raises(AssertionError, match="scene imports services.cosim"):
            test_services_imports_flow_one_way()
    finally:
        f.unlink()


def test_no_import_cycle_between_project_modules():
    mods = project_modules()
    graph = {m: set() for m in mods}
    for path in project_files():
        me = module_name(path)
        for target, _ in imports_of(path):
            while target and target not in mods:  # `from a.b import name` -> a.b
                target = target.rpartition(".")[0]
            if target and target != me and not me.startswith(target + "."):
                graph[me].add(target)  # (a package's __init__ is not a cycle with its modules)
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in graph[m]:
            if state.get(n) == 1:
                cycles.append(" -> ".join(stack[stack.index(n):] + [n]))
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2
    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "\n".join(cycles)


ENGINE = ("sph_engine.solver", "sph_engine.interaction", "sph_engine.neighbours",
          "sph_engine.integrator", "sph_engine.mdbc", "sph_engine.kernels")


@pytest.mark.parametrize("service", ["body", "rotor"])
def test_body_and_rotor_services_do_not_load_the_engine(service):
    """The body and rotor processes parse the scene and build the rigid body, but never load
    the SPH engine's compiled parts (solver, pair loop, neighbour search, integrator, mDBC)."""
    code = (f"import sys\nENGINE = {ENGINE!r}\nimport services.cosim.{service}\n"
            "from services.scene import load_scene\n"
            "from services.assemble.bodies import rigid_body_of\n"
            "s = load_scene('heli-drop-calm')\nrigid_body_of(s.bodies[0], s.dim)\n"
            "print(sorted(m for m in sys.modules if m in ENGINE))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
