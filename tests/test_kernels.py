"""Kernel properties in 2D and 3D, for every kernel (paper eqs. 9-12)."""
import itertools
import math

import numpy as np
import pytest

from sph_engine.kernels import KERNELS, kernel_wf, normalisation, support_factor

CASES = list(itertools.product(KERNELS.values(), (2, 3)))


def lattice(dim, dp, reach):
    k = np.arange(-reach, reach + 1) * dp
    return np.stack([m.ravel() for m in np.meshgrid(*[k] * dim, indexing="ij")])


def wf(kernel, dim, h, pts):
    a = normalisation(kernel, dim, h)
    r2 = (pts ** 2).sum(0)
    out = np.array([kernel_wf(kernel, x, 1.0 / h, a) for x in r2])
    return out[:, 0], out[:, 1], r2


@pytest.mark.parametrize("kernel,dim", CASES)
def test_partition_of_unity_and_zero_gradient_sum(kernel, dim):
    # h = 5 dp: lattice sums converge to the integrals as (dp/h)^2 for the quadratic kernel,
    # whose cusp at q = 0 makes it the slowest (at h = 1.3 dp Wendland sums to 1.010 in 2D)
    dp, h = 0.1, 0.5
    pts = lattice(dim, dp, int(math.ceil(support_factor(kernel) * h / dp)) + 1)
    w, f, _ = wf(kernel, dim, h, pts)
    vol = dp ** dim
    assert abs(w.sum() * vol - 1.0) < 1e-3
    # grad_i W_ij = F x_ij; x_ij = -pts for i at the origin. Scaled by h to be dimensionless.
    grad = (f * -pts).sum(1) * vol * h
    assert np.all(np.abs(grad) < 1e-3)


@pytest.mark.parametrize("kernel,dim", CASES)
def test_non_negative_and_compact(kernel, dim):
    h = 0.13
    s = support_factor(kernel) * h
    r = np.linspace(0.0, 1.5 * s, 2001)
    a = normalisation(kernel, dim, h)
    w = np.array([kernel_wf(kernel, x * x, 1.0 / h, a)[0] for x in r])
    f = np.array([kernel_wf(kernel, x * x, 1.0 / h, a)[1] for x in r])
    assert np.all(w >= 0.0)
    assert np.all(w[r >= s] == 0.0) and np.all(f[r >= s] == 0.0)
    assert np.all(f <= 0.0)  # monotonically decreasing


@pytest.mark.parametrize("kernel,dim", CASES)
def test_gradient_is_derivative(kernel, dim):
    """F = (1/r) dW/dr, checked by central differences away from q = 1 (cubic's joint)."""
    h = 0.1
    a = normalisation(kernel, dim, h)
    for q in (0.3, 0.7, 1.4, 1.8):
        r, e = q * h, 1e-6 * h
        wp = kernel_wf(kernel, (r + e) ** 2, 1 / h, a)[0]
        wm = kernel_wf(kernel, (r - e) ** 2, 1 / h, a)[0]
        f = kernel_wf(kernel, r * r, 1 / h, a)[1]
        assert f * r == pytest.approx((wp - wm) / (2 * e), rel=1e-6)


@pytest.mark.parametrize("kernel,dim", CASES)
def test_normalisation_integral(kernel, dim):
    """Radial quadrature of W over R^dim is one (to the Gaussian truncation, < 5e-4)."""
    h = 1.0
    a = normalisation(kernel, dim, h)
    r = np.linspace(0, support_factor(kernel) * h, 200001)
    w = np.array([kernel_wf(kernel, x * x, 1 / h, a)[0] for x in r[::10]])
    shell = 2 * math.pi * r[::10] if dim == 2 else 4 * math.pi * r[::10] ** 2
    assert np.trapezoid(w * shell, r[::10]) == pytest.approx(1.0, abs=5e-4)
