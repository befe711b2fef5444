"""Write the generic fuselage STL shipped with the heli-drop scenes.

    python scripts/make_fuselage.py                       # services/scene/meshes/generic_fuselage.stl
    python scripts/make_fuselage.py --scale 10 --out full.stl   # full scale (13 m)

The mesh is in metres, x aft from the nose, z up. Mass properties used by the scenes (model
scale 1:10, Froude-scaled from a ~6 t medium helicopter): mass 6.0 kg, CG 0.55 m aft of the
nose and 0.02 m below the cabin axis, Ixx 0.05, Iyy 0.25, Izz 0.22 kg m^2 (full scale: 6000 kg,
5,000 / 25,000 / 22,000 kg m^2; masses scale with s^3, inertias with s^5).
"""
import argparse
from pathlib import Path

from sph_engine.fuselage import generic_fuselage


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", type=float, default=1.0, help="length factor on the 1:10 model")
    ap.add_argument("--out", default=str(Path(__file__).parents[1] / "services" / "scene" / "meshes" / "generic_fuselage.stl"))
    args = ap.parse_args()
    mesh = generic_fuselage(scale=args.scale)
    mesh.export(args.out)
    print(f"{args.out}: {len(mesh.faces)} triangles, volume {mesh.volume:.5f} m^3, "
          f"watertight {mesh.is_watertight}, extents {mesh.extents.round(4).tolist()} m")


if __name__ == "__main__":
    main()
