"""Rotor models as FMUs (rotor/fmu.py): the suite builds its own FMI 2.0 co-simulation FMU from C
(tests/fmu/rotor_lag.c: thrust following fraction x weight through a first-order lag; FMI 2.0
and 3.0 builds of it), runs it
against the analytic lag, saves and restores its state, runs it live over the stack and in
`ditch replay`, and checks the errors of a broken FMU or mapping."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigid_body.dynamics import initial_state
from rotor import Environment, RotorModelError, make_model

sys.path.insert(0, str(Path(__file__).parent))
from fmu.build import VARIABLES, build_fmu  # noqa: E402
from runlog import half_weight_fall_log  # noqa: E402

MAP = {"inputs": {"weight": "weight", "hub_height": "hub_height"},
       "outputs": {"thrust": "thrust", "torque": "torque"}}


@pytest.fixture(scope="module", params=["2.0", "3.0"])
def fmu(request, tmp_path_factory):
    """The test FMU, built once per FMI version."""
    return build_fmu(tmp_path_factory.mktemp("fmu"), version=request.param)


def model(path, **params):
    return make_model(f"fmu:{path}", MAP | params)


STATE = initial_state([0.0, 0.0, 1.0])


def test_thrust_lag_against_the_analytic_first_order_response(fmu):
    """Inputs are held over each step (zero-order hold): a weight step at t = 0.1 s shows from
    the next step on, T(t) = T1 + (T0 - T1) exp(-(t - 0.1) / tau)."""
    m = model(fmu, start={"tau": 0.04})
    light, heavy = Environment(hub_height=1.0, weight=30.0), Environment(hub_height=1.0, weight=90.0)
    ts = np.round(np.arange(0.0, 0.3001, 0.01), 10)
    got = []
    for t in ts:
        f, mo = m.step(t, 0.0, STATE, light if t < 0.1 else heavy)
        got.append(f[2])
        assert mo[2] == pytest.approx(-0.02 * f[2], rel=1e-12)  # torque reaction, ccw rotor
    want = [20.0 if t <= 0.1 else 60.0 + (20.0 - 60.0) * math.exp(-(t - 0.1) / 0.04) for t in ts]
    assert np.allclose(got, want, rtol=1e-12)


def test_saved_state_restores_bit_for_bit(fmu):
    env = [Environment(hub_height=1.0, weight=w) for w in (30.0, 60.0, 45.0, 90.0)]
    a = model(fmu)
    for k in range(3):
        a.step(0.01 * k, 0.0, STATE, env[k % 4])
    saved = a.save_state()
    rest = [a.step(0.01 * k, 0.0, STATE, env[k % 4])[0][2] for k in range(3, 8)]
    b = model(fmu)
    b.restore_state(saved)
    assert [b.step(0.01 * k, 0.0, STATE, env[k % 4])[0][2] for k in range(3, 8)] == rest


@pytest.mark.parametrize("params, match", [
    (MAP | {"inputs": {"weight": "mass"}}, "inputs.weight: the FMU has no variable 'mass'"),
    (MAP | {"inputs": {"weight": "thrust"}}, "variable 'thrust' has causality output, expected input"),
    (MAP | {"outputs": {"thrust": "weight"}}, "variable 'weight' has causality input, expected output"),
    (MAP | {"inputs": {"airspeed": "weight"}}, "inputs.airspeed: not a quantity"),
    (MAP | {"outputs": {"lift": "thrust"}}, "outputs.lift: unknown"),
    (MAP | {"outputs": {"force": ["thrust"]}}, "outputs.force must name 3"),
    (MAP | {"outputs": {}}, "needs force .* or thrust"),
    ({"inputs": {}}, "parameter outputs is required"),
    (MAP | {"start": {"gain": 2.0}}, "start.gain: the FMU has no variable 'gain'"),
    (MAP | {"start": {"tau": "fast"}}, "start.tau must be a finite number"),
    (MAP | {"period": 1}, "unknown parameter"),
])
def test_bad_mappings_name_the_variable(fmu, params, match):
    with pytest.raises(RotorModelError, match=match) as e:
        make_model(f"fmu:{fmu}", params)
    assert str(fmu) in str(e.value)


def test_broken_fmus_are_named(fmu, tmp_path):
    with pytest.raises(RotorModelError, match="no such file"):
        make_model(f"fmu:{tmp_path / 'gone.fmu'}", MAP)
    (tmp_path / "junk.fmu").write_text("not a zip")
    with pytest.raises(RotorModelError, match="junk.fmu: not a readable FMU"):
        make_model(f"fmu:{tmp_path / 'junk.fmu'}", MAP)
    from fmpy import read_model_description
    version = read_model_description(str(fmu)).fmiVersion
    renamed = [("W",) + v[1:] if v[0] == "weight" else v for v in VARIABLES]
    other = build_fmu(tmp_path, "renamed.fmu", renamed, version=version)
    with pytest.raises(RotorModelError, match="renamed.fmu: inputs.weight: the FMU has no variable 'weight' "
                                              "\\(its inputs: W, hub_height\\)"):
        make_model(f"fmu:{other}", MAP)
    # an FMU that fails in doStep: the error names the FMU and the step's times
    from services.assemble.rotor import checked_step
    m = model(fmu, start={"fail_at": 0.015})
    env = Environment(hub_height=1.0, weight=30.0)
    checked_step(m, m.name, 0.0, STATE, env)
    checked_step(m, m.name, 0.01, STATE, env)
    with pytest.raises(RotorModelError, match=r"rotor_lag.fmu: doStep from t = 0.01 s to 0.02 s failed"):
        checked_step(m, m.name, 0.02, STATE, env)
    # tau <= 0: the FMU refuses to initialise
    with pytest.raises(RotorModelError, match="rotor_lag.fmu: initialisation failed"):
        checked_step(model(fmu, start={"tau": 0.0}), "x", 0.0, STATE, env)
    # without state saving there is no checkpoint, and the run is told at its start
    from services.assemble.rotor import check_rotor_state
    nosave = build_fmu(tmp_path, "nosave.fmu", can_save=False, version=version)
    with pytest.raises(RotorModelError, match="cannot save its state"):
        check_rotor_state(make_model(f"fmu:{nosave}", MAP), "nosave")


def ditch(*args, cwd=None, **env):
    return subprocess.run([sys.executable, "-m", "services.cli", *args], capture_output=True,
                          text=True, timeout=600, cwd=cwd,
                          env=dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1]), **env))


def test_fmu_rotor_live_over_the_stack_and_in_replay(fmu, tmp_path):
    """The scene names the FMU relative to itself; the rotor process runs it each coupling step;
    `ditch replay --rotor fmu:...` re-runs it on the recorded body states with the same loads."""
    src = (Path(__file__).parents[1] / "services/scene/scenes/cube-drop-2d.toml").read_text()
    (tmp_path / "scenes").mkdir()
    scene = tmp_path / "scenes" / "fmu.toml"
    rel = os.path.relpath(fmu, scene.parent)
    scene.write_text(src + f'\n[rotor]\nmodel = "fmu:{rel}"\n'
                     'inputs = { weight = "weight", hub_height = "hub_height" }\n'
                     'outputs = { thrust = "thrust" }\nstart = { fraction = 0.5, tau = 0.02 }\n')
    tmp = tmp_path / "tmp"  # where fmpy extracts the FMU
    tmp.mkdir()
    r = ditch("run", str(scene), "--dp", "0.1", "--end", "0.1", "--out", str(tmp_path / "out"),
              TMPDIR=str(tmp))
    assert r.returncode == 0, r.stderr
    assert "recorder, sph, body, rotor" in r.stdout
    # the rotor service freed the FMU and removed what it extracted (it skips the interpreter's
    # teardown as it exits, services/cosim/worker.py, not that)
    assert list(tmp.iterdir()) == []
    # half the weight from the start (the lag starts at its target): the fall is at g/2
    log = half_weight_fall_log(r.stdout)
    r = ditch("replay", log, "--rotor", f"fmu:{os.path.relpath(fmu, tmp_path)}", "--out",
              str(tmp_path / "replayed.mcap"), cwd=tmp_path)
    assert r.returncode == 0 and "new loads identical: True" in r.stdout, r.stdout + r.stderr
