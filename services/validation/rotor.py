"""`ditch validate rotor-inflow`: the shaft-frame rotor (rotor/shaft.py) against momentum theory,
no SPH run: thrust at the trimmed collective and the induced velocity in hover (full scale and
1:10 Froude model), Glauert's induced-velocity curve against the advance ratio (the quartic
root of level flight and its high-speed limit), and the power bucket of a trimmed level flight
against induced + profile + parasite power."""
import math
import time

import numpy as np

from .registry import case

# a medium helicopter (UH-60 class): R 8.18 m, tip speed 221 m/s, 7000 kg, 2 m^2 of flat plate
FULL = {"radius": 8.18, "omega": 27.0, "solidity": 0.082, "mass": 7000.0, "flat_plate": 2.0}
SCALE = 10.0  # the 1:10 Froude model: lengths / 10, speeds / sqrt(10), masses / 1000
MODEL = {"radius": FULL["radius"] / SCALE, "omega": FULL["omega"] * math.sqrt(SCALE),
         "solidity": FULL["solidity"], "mass": FULL["mass"] / SCALE ** 3,
         "flat_plate": FULL["flat_plate"] / SCALE ** 2}
RHO, G = 1.225, 9.81
CD0 = 0.008
SPEEDS = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0)  # [m/s], full scale
MU_OVER_LH = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0)
GATE_HOVER, GATE_INFLOW, GATE_POWER = 1e-9, 1e-9, 1e-6


def _state(v):
    from rigid_body.dynamics import initial_state
    return initial_state([0.0, 0.0, 100.0], v=v)


def _model(rotor, **params):
    from rotor import make_model
    return make_model("shaft-rotor", {"radius": rotor["radius"], "omega": rotor["omega"],
                                      "solidity": rotor["solidity"], "cd0": CD0} | params)


def _env(rotor):
    from rotor import Environment
    return Environment(hub_height=1e6, weight=rotor["mass"] * G, rho_air=RHO)


def hover_rows(rotor, label):
    """Thrust at the collective trimmed for the weight, and v_i against sqrt(T / 2 rho A)."""
    out = _model(rotor, fraction=1.0).evaluate(0.0, _state((0.0, 0.0, 0.0)), _env(rotor))
    w = rotor["mass"] * G
    area = math.pi * rotor["radius"] ** 2
    v_i = out["lam_i"] * rotor["omega"] * rotor["radius"]
    v_h = math.sqrt(out["thrust"] / (2 * RHO * area))
    err = max(abs(out["thrust"] / w - 1), abs(v_i / v_h - 1))
    return {"check": f"hover {label}", "x": 0.0, "value": out["thrust"], "theory": w,
            "error": err, "passed": err <= GATE_HOVER, "induced": v_i, "induced_theory": v_h,
            "collective_deg": math.degrees(out["theta0"])}


def inflow_rows(ct=0.0065):
    """lambda_i / lambda_h of Glauert's formula in level flight (alpha = 0) against the quartic
    root lambda_i^2 = (-mu^2 + sqrt(mu^4 + 4 lambda_h^4)) / 2 (Leishman eq. 2.138)."""
    from rotor import momentum
    lh = math.sqrt(ct / 2)
    rows = []
    for x in MU_OVER_LH:
        mu = x * lh
        got = momentum.induced_inflow(ct, mu, 0.0) / lh
        exact = math.sqrt((-mu ** 2 + math.sqrt(mu ** 4 + 4 * lh ** 4)) / 2) / lh
        err = abs(got / exact - 1)
        rows.append({"check": "Glauert mu/lh", "x": x, "value": got, "theory": exact,
                     "high_speed": 1 / x if x > 0 else math.inf, "error": err,
                     "passed": err <= GATE_INFLOW})
    return rows


def trim(rotor, speed):
    """(collective, cyclic_long) [deg] of a level flight at `speed` [m/s] (nose +x, fuselage
    level, shaft upright): rotor force = (drag, 0, weight); and the model's evaluation there."""
    from scipy.optimize import fsolve
    w = rotor["mass"] * G
    drag = 0.5 * RHO * rotor["flat_plate"] * speed ** 2
    st, env = _state((speed, 0.0, 0.0)), _env(rotor)

    def residual(x):
        f = _model(rotor, collective=x[0], cyclic_long=x[1]).evaluate(0.0, st, env)["force"]
        return [(f[2] - w) / w, (f[0] - drag) / w]
    guess = [math.degrees(_model(rotor, fraction=1.0).theta0(env)), math.degrees(math.atan2(drag, w))]
    x = fsolve(residual, guess, xtol=1e-13)
    return x, _model(rotor, collective=x[0], cyclic_long=x[1]).evaluate(0.0, st, env), drag


def bucket_power(rotor, speed, thrust, drag):
    """P = T v_i + D V + P_0: induced (Glauert, disk at alpha = atan(D / W) to the flight path),
    parasite and profile power (sigma C_d0 / 8)(1 + 4.65 mu^2) rho A (Omega R)^3, written out
    here apart from the model (a fixed-point loop for v_i)."""
    area, tip = math.pi * rotor["radius"] ** 2, rotor["omega"] * rotor["radius"]
    alpha = math.atan2(drag, rotor["mass"] * G)
    vx, vz = speed * math.cos(alpha), speed * math.sin(alpha)  # along and through the disk
    v_h2 = thrust / (2 * RHO * area)
    v_i = math.sqrt(v_h2)
    for _ in range(500):
        v_i = 0.5 * v_i + 0.5 * v_h2 / math.hypot(vx, vz + v_i)
    mu = vx / tip
    p0 = RHO * area * tip ** 3 * rotor["solidity"] * CD0 / 8 * (1 + 4.65 * mu ** 2)
    return thrust * v_i, drag * speed, p0


def bucket_rows(rotor, label, speeds):
    rows = []
    for v in speeds:
        (collective, cyclic), out, drag = trim(rotor, v)
        induced, parasite, profile = bucket_power(rotor, v, out["thrust"], drag)
        theory = induced + parasite + profile
        err = abs(out["power"] / theory - 1)
        rows.append({"check": f"power {label}", "x": v, "value": out["power"], "theory": theory,
                     "induced": induced, "parasite": parasite, "profile": profile, "mu": out["mu"],
                     "collective_deg": collective, "cyclic_deg": cyclic, "error": err,
                     "passed": err <= GATE_POWER})
    return rows


@case(name="rotor-inflow", scene=None,
      reference="momentum theory: hover v_h = sqrt(T / 2 rho A); Glauert's forward-flight inflow "
                "(level-flight quartic); the power bucket P = T v_i + D V + P_0",
      gate=f"hover thrust and v_i within {GATE_HOVER:g}, Glauert within {GATE_INFLOW:g}, trimmed "
           f"power within {GATE_POWER:g} of the formulas",
      dps=(None,), dim=3, takes_set=False, plots=True,
      summary="the shaft-frame rotor against momentum theory: hover, Glauert inflow, power bucket (no run)")
def rotor_inflow(dps, quiet=False, overrides=None, plot=None) -> dict:
    t0 = time.perf_counter()
    runs = [hover_rows(FULL, "full scale"), hover_rows(MODEL, "1:10 model")]
    runs += inflow_rows()
    runs += bucket_rows(FULL, "full scale", SPEEDS)
    runs += bucket_rows(MODEL, "1:10 model", [v / math.sqrt(SCALE) for v in SPEEDS[::3]])
    wall = time.perf_counter() - t0
    for r in runs:  # the common row fields (`ditch validate --all` tabulates them)
        r.update(dp=0.0, particles=0, steps=0, wall_s=round(wall / len(runs), 4))
    if plot:
        draw(plot, runs)
    return {"runs": runs, "passed": all(r["passed"] for r in runs),
            "fields": (("check", "check", ">18"), ("x", "x", "9.3f"), ("value", "value", "11.5g"),
                       ("theory", "theory", "11.5g"), ("error", "error", "9.2e")),
            "notes": ["x: hover 0; Glauert mu / lambda_h (value lambda_i / lambda_h); power: "
                      "airspeed [m/s] (value the rotor's power Q Omega [W])",
                      "independent: v_i against sqrt(T / 2 rho A) and Glauert against the level-flight "
                      "quartic's closed form; consistency: hover thrust = weight (the trim inverts the "
                      "blade-element formula) and the trimmed power against P = T v_i + D V + P_0 written "
                      "apart (the same momentum physics: it checks the trim, the tip-path plane, the "
                      "inflow frame and the torque put together)",
                      "full scale: R 8.18 m, Omega 27 rad/s, sigma 0.082, C_d0 0.008, 7000 kg, "
                      "f 2 m^2; the 1:10 Froude model: R 0.818 m, Omega 85.4 rad/s, 7 kg, f 0.02 m^2",
                      f"{len(runs)} evaluations and trims in {wall:.2f} s"]}


def draw(path, runs):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    gl = [r for r in runs if r["check"].startswith("Glauert")]
    xs = np.linspace(0, max(MU_OVER_LH), 200)
    a.plot(xs, np.sqrt((-xs ** 2 + np.sqrt(xs ** 4 + 4)) / 2), "k-", label="quartic (exact)")
    a.plot(xs[xs > 0.7], 1 / xs[xs > 0.7], "k:", label="high speed C_T / 2 mu")
    a.plot([r["x"] for r in gl], [r["value"] for r in gl], "o", label="shaft-rotor")
    a.set_xlabel("mu / lambda_h")
    a.set_ylabel("lambda_i / lambda_h")
    a.set_title("Glauert inflow, level flight")
    a.legend()
    pw = [r for r in runs if r["check"] == "power full scale"]
    v = [r["x"] for r in pw]
    for key, style in (("induced", "--"), ("parasite", ":"), ("profile", "-.")):
        b.plot(v, [r[key] / 1e3 for r in pw], "k" + style, label=key)
    b.plot(v, [r["theory"] / 1e3 for r in pw], "k-", label="sum (formula)")
    b.plot(v, [r["value"] / 1e3 for r in pw], "o", label="shaft-rotor, trimmed")
    b.set_xlabel("airspeed [m/s]")
    b.set_ylabel("main-rotor power [kW]")
    b.set_title("power bucket (7000 kg, full scale)")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
