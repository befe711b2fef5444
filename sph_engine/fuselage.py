"""A parametric generic helicopter fuselage (cabin, nose, tail boom) as a closed triangle mesh.

The AW159 geometry is not public. This is a lofted body: superellipse cross-sections
|y/a|^n + |z/b|^n = 1 along x, from the nose (x = 0) through the cabin to the end of the tail
boom, closed by caps. Defaults are a medium helicopter at 1:10 model scale (cabin 1.3 m long
overall, 0.26 m wide, 0.30 m high); `scale` multiplies every length.
"""
import numpy as np


def sections(length=1.3, width=0.26, height=0.30, boom=(0.22, 0.28), n_x=48):
    """(x, half width a, half height b, centre z) at n_x stations. boom: boom width and height
    as fractions of the cabin's."""
    x = np.linspace(0.0, length, n_x)
    s = x / length
    a, b, zc = np.empty(n_x), np.empty(n_x), np.empty(n_x)
    for i, t in enumerate(s):
        if t < 0.15:                      # nose: rounded growth
            f = np.sqrt(max(t / 0.15, 1e-4)) * 0.7 + 0.3 * (t / 0.15)
            wa, hb, z = f, 0.55 + 0.45 * f, -0.1 * (1 - f)
        elif t < 0.55:                    # cabin
            wa, hb, z = 1.0, 1.0, 0.0
        elif t < 0.72:                    # taper into the boom, rising to the cabin roof
            u = (t - 0.55) / 0.17
            u = u * u * (3 - 2 * u)
            wa = 1.0 + (boom[0] - 1.0) * u
            hb = 1.0 + (boom[1] - 1.0) * u
            z = 0.5 * (1 - boom[1]) * u
        else:                             # tail boom
            wa, hb, z = boom[0], boom[1], 0.5 * (1 - boom[1])
        a[i], b[i], zc[i] = 0.5 * width * wa, 0.5 * height * hb, height * z
    return x, a, b, zc


def generic_fuselage(length=1.3, width=0.26, height=0.30, exponent=3.0, n_theta=32, n_x=48,
                     scale=1.0):
    """A watertight trimesh.Trimesh of the fuselage, x forward-to-aft, z up, origin at the nose."""
    import trimesh
    x, a, b, zc = sections(length, width, height, n_x=n_x)
    th = np.linspace(0, 2 * np.pi, n_theta, endpoint=False)
    c, s = np.cos(th), np.sin(th)
    # superellipse: y = a sgn(c)|c|^(2/n), z = b sgn(s)|s|^(2/n)
    ey = np.sign(c) * np.abs(c) ** (2 / exponent)
    ez = np.sign(s) * np.abs(s) ** (2 / exponent)
    verts = [[x[i], a[i] * ey[j], zc[i] + b[i] * ez[j]] for i in range(n_x) for j in range(n_theta)]
    faces = []
    for i in range(n_x - 1):
        for j in range(n_theta):
            p, q = i * n_theta + j, i * n_theta + (j + 1) % n_theta
            faces += [[p, p + n_theta, q], [q, p + n_theta, q + n_theta]]
    nose, tail = len(verts), len(verts) + 1
    verts += [[x[0], 0.0, zc[0]], [x[-1], 0.0, zc[-1]]]
    for j in range(n_theta):
        faces.append([nose, j, (j + 1) % n_theta])
        k = (n_x - 1) * n_theta
        faces.append([tail, k + (j + 1) % n_theta, k + j])
    mesh = trimesh.Trimesh(np.asarray(verts) * scale, np.asarray(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh
