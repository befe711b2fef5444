"""Build the test suite's FMU (tests/fmu/rotor_lag.c, an FMI 2.0 or 3.0 co-simulation unit)
with the system C compiler and fmpy's FMI headers: modelDescription.xml +
binaries/<platform>/<identifier>.so, zipped. The description can be altered (a renamed
variable, a wrong causality, no state saving) for the error tests."""
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

HERE = Path(__file__).parent

VARIABLES = [  # name, causality, variability, initial, start
    ("weight", "input", "continuous", None, "0"),
    ("hub_height", "input", "continuous", None, "10"),
    ("thrust", "output", "continuous", "calculated", None),
    ("tau", "parameter", "fixed", "exact", "0.05"),
    ("fraction", "parameter", "fixed", "exact", "0.6666666666666666"),
    ("fail_at", "parameter", "fixed", "exact", "1e30"),
    ("torque", "output", "continuous", "calculated", None),
]


def model_description(variables=VARIABLES, can_save=True, version="2.0"):
    flag = "true" if can_save else "false"
    if version == "3.0":
        return _description3(variables, flag)
    rows = []
    for i, (name, causality, variability, initial, start) in enumerate(variables):
        attrs = f'name="{name}" valueReference="{i}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        real = f'<Real start="{start}"/>' if start is not None else "<Real/>"
        rows.append(f"    <ScalarVariable {attrs}>{real}</ScalarVariable>")
    outs = [i + 1 for i, v in enumerate(variables) if v[1] == "output"]
    unknowns = "".join(f'<Unknown index="{i}"/>' for i in outs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="rotor_lag" guid="{GUID}"
  generationTool="ditchsim tests" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="rotor_lag" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="{flag}" canSerializeFMUstate="{flag}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>{unknowns}</Outputs>
    <InitialUnknowns>{unknowns}</InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _description3(variables, flag):
    rows = []
    for i, (name, causality, variability, initial, start) in enumerate(variables):
        attrs = f'name="{name}" valueReference="{i}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        if start is not None:
            attrs += f' start="{start}"'
        rows.append(f"    <Float64 {attrs}/>")
    rows.append(f'    <Float64 name="time" valueReference="{len(variables)}" causality="independent" '
                f'variability="continuous"/>')  # FMI 3 wants its independent variable declared
    outs = "".join(f'<Output valueReference="{i}"/>' for i, v in enumerate(variables) if v[1] == "output")
    init = outs.replace("Output", "InitialUnknown")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="rotor_lag" instantiationToken="{GUID}"
  generationTool="ditchsim tests">
  <CoSimulation modelIdentifier="rotor_lag3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="{flag}" canSerializeFMUState="{flag}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>{outs}{init}</ModelStructure>
</fmiModelDescription>
"""


GUID = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"


def compile_library(out_dir: Path, version="2.0") -> Path:
    """The FMU's shared library in out_dir, built once per directory and version."""
    import fmpy
    stem = "rotor_lag3" if version == "3.0" else "rotor_lag"
    lib = out_dir / (stem + {"linux": ".so", "darwin": ".dylib"}.get(sys.platform, ".dll"))
    if not lib.exists():
        cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            raise RuntimeError("no C compiler (cc or gcc) to build the test FMU")
        headers = Path(fmpy.__file__).parent / "c-code"
        sources, flags = [str(HERE / "rotor_lag.c")], []
        if version == "3.0":  # fmpy binds every FMI 3 function: the unused ones return fmi3Error
            flags = ["-DFMI3"]
            stubs = out_dir / "fmi3_unused.c"
            stubs.write_text(_fmi3_stubs(headers / "fmi3Functions.h"))
            sources.append(str(stubs))
        subprocess.run([cc, "-shared", "-fPIC", "-O2", *flags, f"-I{headers}", *sources,
                        "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
    return lib


def _fmi3_stubs(header: Path) -> str:
    """C source defining every FMI 3 function rotor_lag.c does not, as `int f(void)` returning
    3 (fmi3Error): compiled apart from the header, so the symbols exist and none is used."""
    import re
    names = re.findall(r"^\s*FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", header.read_text(), re.M)
    source = (HERE / "rotor_lag.c").read_text()
    defined = set(re.findall(r"^\S[^\n(]*\b(fmi3\w+)\(", source, re.M))
    return "".join(f"int {n}(void) {{ return 3; }}\n" for n in names if n not in defined)


def build_fmu(out_dir, name="rotor_lag.fmu", variables=VARIABLES, can_save=True, version="2.0") -> Path:
    import fmpy
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = compile_library(out_dir, version)
    fmu = out_dir / name
    where = fmpy.platform_tuple if version == "3.0" else fmpy.platform
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", model_description(variables, can_save, version))
        z.write(lib, f"binaries/{where}/{lib.name}")
    return fmu
