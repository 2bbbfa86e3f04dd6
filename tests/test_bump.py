"""Blinn bump mapping: jaxshade.rendering.bump (JAX) against jaxshade.reference.bump (numpy) and
analysis."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from jaxshade.reference import bump as ref  # noqa: E402
from jaxshade.rendering import bump  # noqa: E402

SIZES = ((2, 2), (3, 5), (7, 4), (16, 16), (13, 31))
REPEATS = ((1.0, 1.0), (2.0, 3.0), (0.5, -1.5))
MODES = ("blinn", "scale_invariant")
INTERPOLANTS = ("bilinear", "bicubic")
TOL = 1e-10


def assert_close(actual, expected, tol=TOL, what=""):
    """|a − e| ≤ tol · (1 + |e|) elementwise, with a message saying by how much it failed."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape, (what, actual.shape, expected.shape)
    err = np.abs(actual - expected) / (1 + np.abs(expected))
    assert np.all(np.isfinite(actual)), f"{what}: non-finite values"
    assert err.max() <= tol, f"{what}: max scaled error {err.max():.3e} > {tol:.1e}"


def sample_uv(rng, n=40):
    """Random uv plus the awkward ones: 0, 1, negative, > 1, tiny negative (wrap to 1 − 0)."""
    special = [[0, 0], [1, 1], [0, 1], [1, 0], [-1, -1], [2, 0.5], [-0.25, 1.75], [-1e-17, 1]]
    return np.concatenate([np.array(special, float), rng.uniform(-2.5, 3.5, (n, 2))])


def random_frames(rng, n):
    pu = rng.normal(size=(n, 3))
    pv = rng.normal(size=(n, 3))
    big_n = np.cross(pu, pv)
    big_n[::3] *= -1  # some frames flipped to the "front" of a mirrored uv map
    big_n[1::3] += 0.3 * rng.normal(size=big_n[1::3].shape)  # smooth-shading style normals
    return big_n, pu, pv


# ---------------------------------------------------------------------------- JAX vs reference
@pytest.mark.parametrize("interpolant", INTERPOLANTS)
@pytest.mark.parametrize("repeat", REPEATS)
@pytest.mark.parametrize("shape", SIZES)
def test_lookup_matches_reference(shape, repeat, interpolant):
    rng = np.random.default_rng(hash((shape, repeat)) % 2**32)
    table = rng.random(shape)
    uv = sample_uv(rng)
    got = bump.lookup(table, uv, repeat=repeat, interpolant=interpolant)
    want = ref.lookup(table, uv, repeat, interpolant)
    for name, g, w in zip(("F", "Fu", "Fv"), got, want):
        assert_close(g, w, what=f"{name} {shape} {repeat} {interpolant}")


@pytest.mark.parametrize("mode", MODES)
def test_perturbed_normal_matches_reference(mode):
    rng = np.random.default_rng(1)
    big_n, pu, pv = random_frames(rng, 60)
    fu, fv = rng.normal(size=(2, 60)) * 3
    fu[:5] = 0
    fv[:5] = 0  # D = 0: unperturbed
    got = bump.perturbed_normal(big_n, pu, pv, fu, fv, mode=mode)
    want = ref.perturbed_normal(big_n, pu, pv, fu, fv, mode)
    assert_close(got, want, what=mode)
    assert_close(np.linalg.norm(got, axis=-1), np.ones(60), what="unit length")


@pytest.mark.parametrize("interpolant", INTERPOLANTS)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("shape", ((3, 5), (16, 16)))
def test_bump_normal_matches_reference(shape, mode, interpolant):
    rng = np.random.default_rng(2)
    table = rng.random(shape)
    uv = sample_uv(rng, 30)
    big_n, pu, pv = random_frames(rng, len(uv))
    kw = dict(repeat=(2.0, 3.0), scale=0.07, mode=mode, interpolant=interpolant)
    got = bump.bump_normal(table, uv, big_n, pu, pv, **kw)
    want = ref.bump_normal(table, uv, big_n, pu, pv, **kw)
    assert_close(got, want, what=f"{shape} {mode} {interpolant}")


@pytest.mark.parametrize("width", (0.0, 0.3, 1.5, 9.0))
@pytest.mark.parametrize("shape", ((3, 5), (16, 12)))
def test_filter_matches_reference(shape, width):
    table = np.random.default_rng(3).random(shape)
    got = bump.filter_table(table, width)
    assert_close(got, ref.filter_table(table, width), what=f"filter {shape} {width}")
    # a normalised periodic kernel keeps the mean (the same total "height")
    np.testing.assert_allclose(np.mean(got), np.mean(table), rtol=1e-13)
    if width == 0:
        np.testing.assert_array_equal(np.asarray(got), table)


# ---------------------------------------------------------------------------- gradients
def _loss_factory(lib, uv, frames, light, kw, width):
    big_n, pu, pv = frames
    weights = np.linspace(0.5, 1.5, len(uv))

    def loss(table):
        if width:
            table = lib.filter_table(table, width)
        n = lib.bump_normal(table, uv, big_n, pu, pv, **kw)
        return (weights * (n @ light)).sum()

    return loss


@pytest.mark.parametrize("width", (0.0, 1.2))
@pytest.mark.parametrize("interpolant", INTERPOLANTS)
@pytest.mark.parametrize("mode", MODES)
def test_table_gradient_matches_reference_finite_differences(mode, interpolant, width):
    rng = np.random.default_rng(4)
    table = rng.random((5, 7))
    uv = rng.uniform(-1, 2, (25, 2))
    frames = random_frames(rng, len(uv))
    light = np.array([0.3, -0.5, 0.8])
    kw = dict(repeat=(1.0, 2.0), scale=0.3, mode=mode, interpolant=interpolant)
    grad = np.asarray(jax.grad(_loss_factory(bump, uv, frames, light, kw, width))(table))
    ref_loss = _loss_factory(ref, uv, frames, light, kw, width)
    h = 1e-6
    fd = np.zeros_like(table)
    for idx in np.ndindex(table.shape):
        e = np.zeros_like(table)
        e[idx] = h
        fd[idx] = (ref_loss(table + e) - ref_loss(table - e)) / (2 * h)
    rel = np.abs(grad - fd).max() / np.abs(fd).max()
    assert rel <= 1e-6, f"gradient vs reference FD: relative error {rel:.2e}"
    assert np.abs(fd).max() > 1e-3  # the check is not vacuous


# ---------------------------------------------------------------------------- lookup properties
@pytest.mark.parametrize("interpolant", INTERPOLANTS)
def test_lookup_reproduces_entries_at_grid_points(interpolant):
    table = np.random.default_rng(5).random((6, 9))
    r, c = np.meshgrid(np.arange(6), np.arange(9), indexing="ij")
    uv = np.stack([c / 9, r / 6], axis=-1)
    f, _, _ = bump.lookup(table, uv, interpolant=interpolant)
    np.testing.assert_allclose(f, table, atol=1e-13)
    # one period later (and one before) it is the same entry: the table wraps
    f2, _, _ = bump.lookup(table, uv + np.array([1.0, -2.0]), interpolant=interpolant)
    np.testing.assert_allclose(f2, table, atol=1e-13)


@pytest.mark.parametrize("repeat", REPEATS)
def test_central_difference_of_ramp_is_its_slope(repeat):
    h, w = 5, 12
    ramp_u = np.tile(np.arange(w, dtype=float), (h, 1))  # F = x (cells): a periodic sawtooth
    ramp_v = np.tile(np.arange(h, dtype=float)[:, None], (1, w))
    ru, rv = repeat
    rng = np.random.default_rng(6)
    x = rng.uniform(1, w - 2, 30)  # x ± 1 stays off the seam for bilinear
    y = rng.uniform(1, h - 2, 30)
    uv = np.stack([x / (w * ru), y / (h * rv)], axis=-1)
    _, fu, fv = bump.lookup(ramp_u, uv, repeat=repeat)
    np.testing.assert_allclose(fu, ru * w, rtol=1e-12)  # dF/dx = 1 per cell = w per unit
    np.testing.assert_allclose(fv, 0, atol=1e-12)
    _, fu, fv = bump.lookup(ramp_v, uv, repeat=repeat)
    np.testing.assert_allclose(fv, rv * h, rtol=1e-12)
    np.testing.assert_allclose(fu, 0, atol=1e-12)
    # Catmull-Rom reproduces linear data where its 4-sample stencil misses the seam
    x = rng.uniform(1, w - 3, 30)
    uv = np.stack([x / (w * ru), uv[:, 1]], axis=-1)
    f, fu, _ = bump.lookup(ramp_u, uv, repeat=repeat, interpolant="bicubic")
    np.testing.assert_allclose(fu, ru * w, rtol=1e-12)
    np.testing.assert_allclose(f, x, rtol=1e-12)


def test_bicubic_derivative_is_derivative_of_bicubic_value():
    table = np.random.default_rng(7).random((7, 10))
    uv = np.random.default_rng(8).uniform(-1, 2, (40, 2))
    repeat = (2.0, 3.0)
    h = 1e-6

    def value(p):
        return np.asarray(bump.lookup(table, p, repeat=repeat, interpolant="bicubic")[0])

    _, fu, fv = bump.lookup(table, uv, repeat=repeat, interpolant="bicubic")
    du = np.array([h, 0.0])
    dv = np.array([0.0, h])
    np.testing.assert_allclose(
        fu, (value(uv + du) - value(uv - du)) / (2 * h), rtol=1e-6, atol=1e-6
    )
    np.testing.assert_allclose(
        fv, (value(uv + dv) - value(uv - dv)) / (2 * h), rtol=1e-6, atol=1e-6
    )
    # and autodiff through the lookup agrees with the analytic derivative
    g = jax.vmap(jax.grad(lambda p: bump.lookup(table, p, repeat=repeat, interpolant="bicubic")[0]))
    np.testing.assert_allclose(g(jnp.asarray(uv)), np.stack([fu, fv], -1), rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------------- Blinn's approximation
def _sin_f(u, v):
    """A smooth displacement with its exact derivatives; nonzero almost everywhere."""
    f = 0.6 + np.sin(3 * u) * np.cos(2 * v)
    fu = 3 * np.cos(3 * u) * np.cos(2 * v)
    fv = -2 * np.sin(3 * u) * np.sin(2 * v)
    return f, fu, fv


def _surface(kind, u, v):
    """(Pu, Pv, unit normal, ∂n/∂u, ∂n/∂v) of a plane, cylinder (R = 2) or unit sphere."""
    one, zero = np.ones_like(u), np.zeros_like(u)
    if kind == "plane":  # P = (2u, 0.5v, 0): anisotropic, so |Pu| ≠ |Pv|
        pu = np.stack([2 * one, zero, zero], -1)
        pv = np.stack([zero, 0.5 * one, zero], -1)
        n = np.stack([zero, zero, one], -1)
        return pu, pv, n, 0 * n, 0 * n
    if kind == "cylinder":  # P = (R cos u, R sin u, v)
        r = 2.0
        n = np.stack([np.cos(u), np.sin(u), zero], -1)
        nu = np.stack([-np.sin(u), np.cos(u), zero], -1)
        return r * nu, np.stack([zero, zero, one], -1), n, nu, 0 * n
    if kind == "sphere":  # P = (cos v cos u, cos v sin u, sin v): n = P, n_u = Pu, n_v = Pv
        n = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], -1)
        pu = np.stack([-np.cos(v) * np.sin(u), np.cos(v) * np.cos(u), zero], -1)
        pv = np.stack([-np.sin(v) * np.cos(u), -np.sin(v) * np.sin(u), np.cos(v)], -1)
        return pu, pv, n, pu, pv
    raise ValueError(kind)


def blinn_angle_error(kind, eps, u, v):
    """Angle between Blinn's N' and the exact normal of P + eps F n (radians, per point)."""
    pu, pv, n, nu, nv = _surface(kind, u, v)
    f, fu, fv = _sin_f(u, v)
    # exact: Q_u = P_u + eps (F_u n + F n_u), Q_v likewise; normal = Q_u × Q_v
    qu = pu + eps * (fu[:, None] * n + f[:, None] * nu)
    qv = pv + eps * (fv[:, None] * n + f[:, None] * nv)
    exact = np.cross(qu, qv)
    approx = np.asarray(bump.perturbed_normal(np.cross(pu, pv), pu, pv, eps * fu, eps * fv))
    return np.arctan2(np.linalg.norm(np.cross(approx, exact), axis=-1), (approx * exact).sum(-1))


def _points():
    rng = np.random.default_rng(9)
    return rng.uniform(0, 2 * np.pi, 50), rng.uniform(-1.2, 1.2, 50)


def test_blinn_is_exact_on_a_plane():
    # on a plane n_u = n_v = 0, so the term Blinn drops (F (N/|N|)_u) is zero: no error at all
    u, v = _points()
    for eps in (1e-3, 0.1, 1.0, 10.0):
        assert blinn_angle_error("plane", eps, u, v).max() < 1e-12


@pytest.mark.parametrize("kind", ("cylinder", "sphere"))
def test_blinn_error_falls_like_eps_squared(kind):
    u, v = _points()
    eps = np.geomspace(1e-4, 1e-2, 6)
    err = np.array([blinn_angle_error(kind, e, u, v).max() for e in eps])
    slope = np.polyfit(np.log(eps), np.log(err), 1)[0]
    assert 1.8 <= slope <= 2.2, f"{kind}: fitted order {slope:.3f}, errors {err}"


# ---------------------------------------------------------------------------- orientation, scale
@pytest.mark.parametrize("mirrored", (False, True))
def test_bump_displaces_toward_the_given_front_normal(mirrored):
    """With a mirrored uv map, N flipped to the front must still give the displaced surface."""
    s = -1.0 if mirrored else 1.0
    # plane z = 0, front +z; u = x / 3, v = s y / 2  =>  Pu = (3, 0, 0), Pv = (0, 2 s, 0)
    pu, pv = np.array([3.0, 0, 0]), np.array([0, 2 * s, 0.0])
    front = np.array([0, 0, 1.0])
    table = np.random.default_rng(10).random((8, 8))
    uv = np.random.default_rng(11).uniform(0, 1, (20, 2))
    eps = 0.05
    got = bump.bump_normal(table, uv, front, pu, pv, scale=eps)
    # exact normal of z = eps F(u(x, y), v(x, y)), using the lookup's own derivatives
    _, fu, fv = bump.lookup(table, uv)
    dzdx, dzdy = eps * np.asarray(fu) / 3, eps * np.asarray(fv) * s / 2
    exact = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], -1)
    exact /= np.linalg.norm(exact, axis=-1, keepdims=True)
    np.testing.assert_allclose(got, exact, atol=1e-13)


def test_uv_frame_and_tangents():
    rng = np.random.default_rng(12)
    p0, pu, pv = rng.normal(size=(3, 3)) + np.array([1e3, 0, 0])
    uv = np.array([[0, 0], [1, 0], [1.3, 1], [0.2, 0.8], [-0.4, 0.5]])
    verts = p0 + uv[:, :1] * pu + uv[:, 1:] * pv
    got_pu, got_pv = bump.uv_tangents(verts, uv)
    np.testing.assert_allclose(got_pu, pu, atol=1e-9)
    np.testing.assert_allclose(got_pv, pv, atol=1e-9)
    ref_pu, ref_pv = ref.uv_tangents(verts, uv)
    np.testing.assert_allclose(got_pu, ref_pu, atol=1e-9)
    # N follows the front (Newell) normal: ring order reversed => N flips, Pu and Pv don't
    from jaxshade.scene.model import newell_normal

    for ring, ruv in ((verts, uv), (verts[::-1], uv[::-1])):
        big_n, a, b = bump.uv_frame(ring, ruv)
        assert big_n @ newell_normal(ring) > 0
        np.testing.assert_allclose(np.abs(big_n), np.abs(np.cross(a, b)), atol=1e-9)
    with pytest.raises(ValueError, match="collinear"):
        bump.uv_tangents(verts[:3], np.array([[0, 0], [1, 1], [2, 2.0]]))
    with pytest.raises(ValueError, match="shape"):
        bump.uv_tangents(verts, uv[:3])


def test_scale_dependence_blinn_flattens_scale_invariant_keeps_angle():
    """Blinn section 4 / figure 9: scale the object by s, keep F."""
    rng = np.random.default_rng(13)
    pu, pv = rng.normal(size=(2, 3))
    fu, fv = 0.4, -0.7

    def tan_angle(mode, s):
        big_n = np.cross(s * pu, s * pv)
        n1 = np.asarray(bump.perturbed_normal(big_n, s * pu, s * pv, fu, fv, mode=mode))
        nhat = big_n / np.linalg.norm(big_n)
        return np.linalg.norm(np.cross(nhat, n1)) / (nhat @ n1)

    for s in (0.1, 2.0, 10.0):
        np.testing.assert_allclose(tan_angle("blinn", s), tan_angle("blinn", 1.0) / s, rtol=1e-10)
        np.testing.assert_allclose(tan_angle("scale_invariant", s), np.hypot(fu, fv), rtol=1e-10)


# ---------------------------------------------------------------------------- robustness
TABLES = {
    "flat": np.zeros((6, 6)),
    "constant": np.full((6, 6), 0.7),
    "step": np.where(np.arange(6)[None, :] < 3, 0.0, 1.0) * np.ones((6, 1)),
}


@pytest.mark.parametrize("dtype", (np.float32, np.float64))
@pytest.mark.parametrize("mode", MODES)
def test_finite_values_and_gradients(mode, dtype):
    uv = np.array([[0.0, 0.0], [0.5, 0.5], [0.49, 0.1], [1.0, 1.0], [0.25, 0.7]], dtype)
    front = np.array([0.0, 0.0, 2.0], dtype)
    pu = np.array([1.0, 0.0, 0.0], dtype)
    pv = np.array([0.0, 1.0, 0.0], dtype)

    def loss(table, uv, front, pu, pv, scale):
        out = 0.0
        for interpolant in INTERPOLANTS:
            n = bump.bump_normal(
                table, uv, front, pu, pv, scale=scale, mode=mode, interpolant=interpolant
            )
            out = out + jnp.sum(n @ jnp.array([0.2, 0.3, 0.9], dtype))
        return out, n

    value_and_grad = jax.jit(jax.value_and_grad(loss, argnums=range(6), has_aux=True))
    for name, table in TABLES.items():
        for scale in (1.0, 1e4):  # 1e4: bumps far steeper than the surface is wide
            (value, n), grads = value_and_grad(table.astype(dtype), uv, front, pu, pv, dtype(scale))
            what = f"{name} table, scale {scale}"
            assert n.dtype == dtype
            assert np.isfinite(float(value)), what
            for g in grads:
                assert np.all(np.isfinite(np.asarray(g))), what
            np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1, rtol=1e-5, err_msg=what)
            # N' = N + D with D ⊥ N never points to the back, however large the bumps
            assert np.all(np.asarray(n) @ np.array([0, 0, 1.0]) > 0), what
            if name != "step":
                np.testing.assert_allclose(n, np.broadcast_to([0, 0, 1], n.shape), atol=1e-6)
            elif scale > 1:  # huge step: at the edge the normal is nearly in the tangent plane
                assert abs(float(n[2, 2])) < 1e-2, what


@pytest.mark.parametrize("dtype", (np.float32, np.float64))
@pytest.mark.parametrize("mode", MODES)
def test_perturbed_normal_gradient_finite_at_zero_perturbation(mode, dtype):
    args = [np.array(a, dtype) for a in ([0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0], 0.0, 0.0)]
    jac = jax.jacobian(lambda *a: bump.perturbed_normal(*a, mode=mode), argnums=range(5))(*args)
    for j in jac:
        assert np.all(np.isfinite(np.asarray(j)))
    # degenerate N = 0: zero vector out, finite gradients
    args[0] = np.zeros(3, dtype)
    out = bump.perturbed_normal(*args, mode=mode)
    np.testing.assert_array_equal(out, 0)


def test_jit_and_vmap():
    table = np.random.default_rng(14).random((8, 5))
    uv = np.random.default_rng(15).random((4, 3, 2))
    f = jax.jit(bump.bump_normal, static_argnames=("mode", "interpolant"))
    out = f(table, uv, np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    assert out.shape == (4, 3, 3)
    want = ref.bump_normal(table, uv, [0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0])
    assert_close(out, want)


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize("shape", ((1, 1), (1, 5), (5, 1), (3,), (2, 2, 2)))
def test_bad_table_shape_raises(shape):
    with pytest.raises(ValueError, match="table"):
        bump.lookup(np.zeros(shape), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="table"):
        bump.filter_table(np.zeros(shape), 1.0)


def test_bad_arguments_raise():
    table = np.zeros((4, 4))
    with pytest.raises(ValueError, match="'nearest'"):
        bump.lookup(table, np.zeros(2), interpolant="nearest")
    with pytest.raises(ValueError, match="'phong'"):
        bump.perturbed_normal(np.ones(3), np.ones(3), np.ones(3), 0.0, 0.0, mode="phong")
    with pytest.raises(ValueError, match="'phong'"):
        bump.bump_normal(table, np.zeros(2), np.ones(3), np.ones(3), np.ones(3), mode="phong")
    with pytest.raises(ValueError, match="uv"):
        bump.lookup(table, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="repeat"):
        bump.lookup(table, np.zeros(2), repeat=2.0)
    for width in (-1.0, float("nan"), "2"):
        with pytest.raises(ValueError, match="width"):
            bump.filter_table(table, width)


def test_bump_accuracy_experiment_runs_tiny(tmp_path):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).parent.parent / "experiments" / "bump_accuracy.py"
    spec = importlib.util.spec_from_file_location("bump_accuracy", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(["--quick", "--out", str(tmp_path)])
    rows = list(open(tmp_path / "bump_accuracy_order.csv"))
    assert len(rows) == 1 + 3 * 6  # header + 3 surfaces x 6 eps values
    assert (tmp_path / "bump_accuracy_scale.csv").exists()
