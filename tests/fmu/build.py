"""Build the test suite's FMU (tests/fmu/rotor_lag.c, FMI 2.0 co-simulation) with the system C
compiler and fmpy's FMI headers: modelDescription.xml + binaries/<platform>/rotor_lag.so,
zipped. The description can be altered (a renamed variable, a wrong causality) for the error
tests."""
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


def model_description(variables=VARIABLES, can_save=True):
    rows = []
    for i, (name, causality, variability, initial, start) in enumerate(variables):
        attrs = f'name="{name}" valueReference="{i}" causality="{causality}" variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        real = f'<Real start="{start}"/>' if start is not None else "<Real/>"
        rows.append(f"    <ScalarVariable {attrs}>{real}</ScalarVariable>")
    outs = [i + 1 for i, v in enumerate(variables) if v[1] == "output"]
    unknowns = "".join(f'<Unknown index="{i}"/>' for i in outs)
    flag = "true" if can_save else "false"
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="rotor_lag" guid="{{8c4e810f-3df3-4a00-8276-176fa3c9f000}}"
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


def platform():
    from fmpy import platform as p
    return p


def compile_library(out_dir: Path) -> Path:
    """rotor_lag.so (or .dylib / .dll) in out_dir, built once per directory."""
    import fmpy
    lib = out_dir / ("rotor_lag" + {"linux": ".so", "darwin": ".dylib"}.get(sys.platform, ".dll"))
    if not lib.exists():
        cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            raise RuntimeError("no C compiler (cc or gcc) to build the test FMU")
        headers = Path(fmpy.__file__).parent / "c-code"
        subprocess.run([cc, "-shared", "-fPIC", "-O2", f"-I{headers}", str(HERE / "rotor_lag.c"),
                        "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
    return lib


def build_fmu(out_dir, name="rotor_lag.fmu", variables=VARIABLES, can_save=True) -> Path:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = compile_library(out_dir)
    fmu = out_dir / name
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", model_description(variables, can_save))
        z.write(lib, f"binaries/{platform()}/rotor_lag{lib.suffix}")
    return fmu
