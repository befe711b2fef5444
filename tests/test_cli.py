"""The `ditch` command line, as a user calls it."""
import json
import subprocess
import sys


from services.cli import main


def ditch(*args):
    return subprocess.run([sys.executable, "-m", "services.cli", *args], capture_output=True,
                          text=True, timeout=600)


def test_scenes_lists_builtins(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in ("hydrostatic-2d", "dam-break-2d", "dam-break-3d"):
        assert name in out


def small_scene(tmp_path, sph_extra, tail=""):
    """A 2D half-filled tank scene file with extra [sph] lines (and any tables after)."""
    f = tmp_path / "scene.toml"
    f.write_text('[tank]\nsize = [1.0, 1.0]\n[[fluid]]\nmin = [0.0, 0.0]\nmax = [0.5, 0.5]\n'
                 f'[sph]\ndp = 0.05\n{sph_extra}\n{tail}')
    return str(f)


def test_bad_scene_is_refused_before_work(tmp_path):
    r = ditch("run", small_scene(tmp_path, 'viscosity = "sticky"'))
    assert r.returncode == 2
    assert "sph.viscosity" in r.stderr and "Traceback" not in r.stderr


def test_validate_json_shape_and_exit_1_when_the_gate_fails():
    """c0 = 4 m/s is below the free-fall speed sqrt(2 g H) = 4.4 m/s of this 1 m column, so the
    water is not weakly compressible (its hydrostatic compression g H / c0^2 alone is 61 %)
    and its pressure cannot follow rho0 g (H - z) to 2 %: the gate must fail (measured 30 %),
    and `validate` exits 1 (not 0, nor a crash)."""
    r = ditch("validate", "hydrostatic", "--dp", "0.05", "--json", "--set", "sph.c0=4.0")
    assert r.returncode == 1, r.stderr
    res = json.loads(r.stdout)
    assert res["case"] == "hydrostatic" and res["passed"] is False
    assert res["overrides"] == {"sph.c0": 4.0}
    (run,) = res["runs"]
    assert set(run) >= {"dp", "particles", "steps", "wall_s", "error", "passed"}
    assert run["dp"] == 0.05 and run["particles"] > 0 and run["steps"] > 0
    assert run["passed"] is False and run["error"] > 0.1, run


def test_run_prints_summary(tmp_path):
    r = ditch("run", "dam-break-2d", "--dp", "0.05", "--end", "0.05", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "particle-steps/s" in r.stdout and "components: recorder, sph" in r.stdout
    assert "run.mcap" in r.stdout


def test_stability_error_is_one_clear_line(tmp_path):
    r = ditch("run", small_scene(tmp_path, "dt_fixed = 0.05", "[time]\nend = 2.0\n"), "--out",
              str(tmp_path))
    assert r.returncode == 3
    assert "run stopped" in r.stderr and "Likely cause" in r.stderr and "Traceback" not in r.stderr


def test_in_process_run(tmp_path):
    r = ditch("run", "cube-drop-2d", "--dp", "0.1", "--end", "0.05", "--in-process")
    assert r.returncode == 0, r.stderr
    assert "in-process" in r.stdout and "body        x =" in r.stdout


def test_set_overrides_any_scene_key_through_the_stack(tmp_path):
    """--set reaches every service: a cube drop with mDBC boundaries over Zenoh."""
    r = ditch("run", "cube-drop-2d", "--dp", "0.1", "--end", "0.03", "--out", str(tmp_path),
              "--set", "boundary.method=mdbc", "--set", "sph.alpha=0.05")
    assert r.returncode == 0, r.stderr
    assert "components: recorder, sph, body" in r.stdout and "body        step" in r.stdout
    bad = ditch("run", "cube-drop-2d", "--set", "boundary.method")
    assert bad.returncode == 2 and "TABLE.KEY=VALUE" in bad.stderr
    bad = ditch("run", "cube-drop-2d", "--set", "sph.kernal=cubic")
    assert bad.returncode == 2 and "sph.kernal" in bad.stderr and "Traceback" not in bad.stderr


def test_validate_with_set_prints_the_override_and_exit_0_when_the_gate_passes():
    """The still tank with mDBC walls at dp = 0.05 is within the 2 % gate (tests/test_mdbc.py
    runs the same tank), so `validate` exits 0 and prints the gate table with the override."""
    r = ditch("validate", "hydrostatic", "--dp", "0.05", "--set", "boundary.method=mdbc")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    from services.validation.registry import cases
    assert lines[:3] == ["hydrostatic: p = rho0 g (H - z)",
                         f"gate: {cases()['hydrostatic'].gate}",
                         "with boundary.method = 'mdbc'"]
    assert "RMS pressure error <= 2% of rho0 g H" in lines[1] and "sum m / rho" in lines[1]
    assert lines[3].split() == ["dp", "[m]", "particles", "steps", "wall", "[s]", "error", "result"]
    dp, particles, steps, wall_s, error, result = lines[4].split()
    assert (dp, result) == ("0.05", "pass") and int(particles) > 0 and int(steps) > 0
    assert 0 < float(error) <= 0.02
    assert lines[5:] == ["PASSED"]
    bad = ditch("validate", "--all", "--set", "sph.alpha=0.1")
    assert bad.returncode == 2 and "--set applies to one CASE" in bad.stderr


def test_validate_at_a_resolution_too_coarse_for_the_case_says_so(capsys):
    """hydrostatic at dp = 0.2 has no particle 3h from the walls: exit 2 and the reason, not a
    NaN error reported as a failed gate."""
    assert main(["validate", "hydrostatic", "--dp", "0.2"]) == 2
    err = capsys.readouterr().err
    assert "too coarse" in err and "dp = 0.2" in err


def test_validate_help_lists_every_registered_case(capsys):
    from services.validation.registry import cases
    import pytest
    with pytest.raises(SystemExit):
        main(["validate", "--help"])
    out = capsys.readouterr().out
    for name, c in cases().items():
        assert name in out and c.summary in out
