"""Tests for jaxshade.fitting, against toy models of the RenderModel protocol (written here).

The toys are small closed-form "renderers" whose parameter → image maps are known exactly,
so every recovered value is checked against the value that made the target, never against
the code under test.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import lineax as lx  # noqa: E402
import numpy as np  # noqa: E402
import optimistix as optx  # noqa: E402
import pytest  # noqa: E402

from jaxshade.fitting import (  # noqa: E402
    FitError,
    Identity,
    Positive,
    UnitDirection,
    cramer_rao,
    default_solver,
    fit,
    fitted_residuals,
    image_residuals,
    select_ambient,
    select_bump_table,
    select_light_direction,
    select_light_intensity,
    select_light_position,
)
from jaxshade.rendering.params import (  # noqa: E402
    CameraParams,
    DirectionalLightParams,
    PointLightParams,
    RenderParams,
)

ROWS = COLS = 32
_r, _c = np.mgrid[0:ROWS, 0:COLS]
X = jnp.asarray((_c + 0.5) / COLS)  # pixel centres in [0, 1]
Y = jnp.asarray((_r + 0.5) / ROWS)
TINT = jnp.array([1.0, 0.7, 0.4])


def make_params(light, ambient=0.05, tables=()):
    camera = CameraParams(
        eye=jnp.array([0.0, 0.0, 5.0]),
        target=jnp.zeros(3),
        up=jnp.array([0.0, 1.0, 0.0]),
        fov_y_deg=jnp.array(40.0),
    )
    return RenderParams(
        lights=(light,),
        camera=camera,
        ambient=jnp.asarray(ambient, dtype=float),
        background=jnp.array(0.0),
        bump_tables=tuple(jnp.asarray(t, dtype=float) for t in tables),
    )


def point(position, intensity=4.0, **kw):
    light = PointLightParams(jnp.asarray(position, float), jnp.asarray(intensity, float))
    return make_params(light, **kw)


def directional(direction, irradiance=1.0, **kw):
    light = DirectionalLightParams(jnp.asarray(direction, float), jnp.asarray(irradiance, float))
    return make_params(light, **kw)


def blob(cx, cy, width, amplitude):
    g = amplitude * jnp.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * width**2))
    return g[..., None] * TINT[None, None, :]


class ToyTopologyError(RuntimeError):
    pass


# --- A point light over a "floor" cut into cells --------------------------------------------
# The topology is the cell k = floor(lx / CELL) the light's x lies in. The model for cell k is
# exact inside its cell; outside it extrapolates with a blob centre that runs ahead of lx
# quadratically, so a fixed-topology solve toward a target beyond the cell stops short, in the
# next cell: reaching a target two cells away takes (at least) two refreshes.
CELL = 0.15
EXTRAPOLATION = 0.1


def cell_of(params) -> int:
    return int(np.floor(float(params.lights[0].position[0]) / CELL))


class ToyPointModel:
    _by_cell: dict[int, ToyPointModel] = {}

    @classmethod
    def for_cell(cls, cell: int) -> ToyPointModel:
        """One model object per cell, so tests share compiled solves (fit caches by model)."""
        return cls._by_cell.setdefault(cell, cls(cell))

    def __init__(self, cell: int):
        self.cell = cell
        self.lo, self.hi = cell * CELL, (cell + 1) * CELL
        self.checked = 0

    def image(self, params):
        light = params.lights[0]
        lx, ly, lz = light.position
        ahead = jnp.maximum(lx - self.hi, 0.0) ** 2 - jnp.maximum(self.lo - lx, 0.0) ** 2
        cx = lx + ahead / EXTRAPOLATION
        return blob(cx, ly, 0.06 * lz, light.intensity / lz**2) + params.ambient

    def refresh(self, params):
        cell = cell_of(params)
        return self if cell == self.cell else ToyPointModel.for_cell(cell)

    @property
    def signature(self):
        return ("toy-point", self.cell)

    def check(self, params):
        self.checked += 1
        lx = float(params.lights[0].position[0])
        if not self.lo <= lx <= self.hi:
            raise ToyTopologyError(f"lx={lx} outside cell {self.cell}")


class ToyDirectionalModel:
    """A blob where a directional light's ray through (0.5, 0.5, 1) meets z = 0; scale free."""

    signature = "toy-directional"

    def image(self, params):
        light = params.lights[0]
        u = light.direction / jnp.linalg.norm(light.direction)
        cx, cy = 0.5 + 0.3 * u[0] / -u[2], 0.5 + 0.3 * u[1] / -u[2]
        return blob(cx, cy, 0.1, light.irradiance * -u[2]) + params.ambient

    def refresh(self, params):
        return self

    def check(self, params):
        if not float(params.lights[0].direction[2]) < 0:
            raise ToyTopologyError("light travels upward")


class ToyTableModel:
    """image[..., c] = T + a_c * laplacian(T) + 0.05 T**2 for a periodic table T: one
    residual per pixel and channel, a sparse, well-conditioned, mildly nonlinear map."""

    signature = "toy-table"
    A = (0.05, 0.1, -0.05)

    def image(self, params):
        t = params.bump_tables[0]
        lap = (
            jnp.roll(t, 1, 0) + jnp.roll(t, -1, 0) + jnp.roll(t, 1, 1) + jnp.roll(t, -1, 1) - 4 * t
        )
        return jnp.stack([t + a * lap + 0.05 * t**2 for a in self.A], axis=-1)

    def refresh(self, params):
        return self

    def check(self, params):
        pass


LM = optx.LevenbergMarquardt(rtol=1e-12, atol=1e-12)  # shared: one compile per problem
TRUE_POSITION = np.array([0.34, 0.55, 2.0])  # in cell 2
TRUE_DIRECTION = np.array([0.3, -0.2, -1.0]) / np.linalg.norm([0.3, -0.2, -1.0])


def point_target(position=TRUE_POSITION, intensity=4.0):
    p = point(position, intensity)
    return ToyPointModel.for_cell(cell_of(p)).image(p)


def fit_position(cell, p0, **kw):
    """``fit`` of light 0's position on the toy model of ``cell`` against ``point_target()``."""
    return fit(
        ToyPointModel.for_cell(cell), p0, point_target(), select=select_light_position(0), **kw
    )


def angle_between(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


# --- recovery ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "solver",
    [LM, optx.BFGS(rtol=1e-12, atol=1e-12)],
    ids=["LM", "BFGS"],
)
def test_point_light_position_recovered(solver):
    p0 = point([0.37, 0.5, 1.8])  # same cell as the truth
    model = ToyPointModel.for_cell(cell_of(p0))
    checked = model.checked
    res = fit(model, p0, point_target(), select=select_light_position(0), solver=solver)
    assert res.succeeded and res.topology_updates == 0
    np.testing.assert_array_less(np.abs(np.asarray(res.value) - TRUE_POSITION), 1e-8)
    np.testing.assert_array_equal(res.params.lights[0].position, res.value)
    assert res.loss < 1e-20
    assert res.iterations == len(res.loss_history) > 1
    assert model.checked == checked + 1
    # The loss of the last accepted point never goes up.
    assert np.all(np.diff(res.loss_history) <= 1e-15)


def test_directional_light_direction_recovered_through_unit_direction():
    start = np.array([0.45, -0.05, -1.0])
    start *= 3.0 / np.linalg.norm(start)  # the start's length is irrelevant
    assert np.degrees(angle_between(start, TRUE_DIRECTION)) > 9
    p0 = directional(start)
    model = ToyDirectionalModel()
    target = model.image(directional(TRUE_DIRECTION))
    res = fit(model, p0, target, select=select_light_direction(0), solver=LM)
    fitted = np.asarray(res.params.lights[0].direction)
    assert angle_between(fitted, TRUE_DIRECTION) <= 1e-8
    assert abs(np.linalg.norm(fitted) - 1) < 1e-14
    np.testing.assert_array_equal(fitted, res.value)


def test_unit_direction_chart_is_centred_and_isometric():
    anchor = jnp.array([0.2, -3.0, 0.5])
    ud = UnitDirection()
    z0 = ud.to_internal(anchor, anchor)
    np.testing.assert_allclose(z0, 0.0, atol=1e-15)
    np.testing.assert_allclose(ud.to_user(z0, anchor), anchor / jnp.linalg.norm(anchor), 1e-15)
    jac = jax.jacfwd(ud.to_user)(z0, anchor)  # (3, 2): orthonormal columns ⟂ anchor
    np.testing.assert_allclose(jac.T @ jac, np.eye(2), atol=1e-14)
    np.testing.assert_allclose(anchor @ jac, 0.0, atol=1e-14)
    v = jnp.array([1.0, -2.0, 0.3])
    np.testing.assert_allclose(
        ud.to_user(ud.to_internal(v, anchor), anchor), v / jnp.linalg.norm(v), atol=1e-15
    )


def test_positive_intensity_recovered_from_far_start():
    p0 = point(TRUE_POSITION, intensity=0.05)
    res = fit(
        ToyPointModel.for_cell(2),
        p0,
        point_target(intensity=4.0),
        select=select_light_intensity(0),
        solver=LM,
    )
    assert abs(float(res.value) - 4.0) < 1e-9


def test_positive_keeps_intensity_positive_where_identity_goes_negative():
    # A target darker than ambient where the blob would be: the unconstrained least-squares
    # intensity is negative (-0.5); Positive() must stay > 0 throughout and head for 0.
    target = point_target(intensity=-0.5)
    p0 = point(TRUE_POSITION, intensity=1.0)
    solver = LM
    free = fit(
        ToyPointModel.for_cell(2),
        p0,
        target,
        select=select_light_intensity(0),
        parameterisation=Identity(),
        solver=solver,
    )
    assert abs(float(free.value) + 0.5) < 1e-9  # shows the constraint matters for this target
    seen = []
    pos = fit(
        ToyPointModel.for_cell(2),
        p0,
        target,
        select=select_light_intensity(0),
        solver=solver,
        max_steps=50,
        throw=False,
        callback=lambda info: seen.append(float(info.value)),
    )
    assert seen and min(seen) > 0 and float(pos.params.lights[0].intensity) > 0
    assert float(pos.value) < 0.1  # and it did move towards the boundary


def test_two_unknown_kinds_with_a_parameterisation_per_part():
    p0 = point([0.36, 0.52, 2.1], intensity=3.0)
    select = lambda p: (p.lights[0].position, p.lights[0].intensity)
    res = fit(
        ToyPointModel.for_cell(2),
        p0,
        point_target(intensity=4.0),
        select=select,
        parameterisation=(Identity(), Positive()),
        solver=LM,
    )
    position, intensity = res.value
    np.testing.assert_array_less(np.abs(np.asarray(position) - TRUE_POSITION), 1e-8)
    assert abs(float(intensity) - 4.0) < 1e-8


def test_ambient_recovered_with_mask_and_weights():
    p0 = point(TRUE_POSITION)
    truth = point(TRUE_POSITION, ambient=0.2)
    target = np.array(ToyPointModel.for_cell(2).image(truth))
    mask = np.zeros((ROWS, COLS), bool)
    mask[:, : COLS // 2] = True
    target[:, COLS // 2 :] = 1e3  # masked out: must not matter
    weights = np.linspace(0.5, 2.0, ROWS * COLS * 3).reshape(ROWS, COLS, 3)
    res = fit(
        ToyPointModel.for_cell(2), p0, target, select=select_ambient(), mask=mask, weights=weights
    )
    assert abs(float(res.value) - 0.2) < 1e-10


def test_image_residuals_weighting_and_mask():
    p = point(TRUE_POSITION)
    model = ToyPointModel.for_cell(2)
    image = np.asarray(model.image(p))
    target = image + 0.5
    weights = np.full(image.shape, 4.0)
    mask = np.zeros(image.shape, bool)
    mask[3, 4, 1] = mask[10, 0, 2] = True
    r = image_residuals(model, target, mask=mask, weights=weights)(p)
    np.testing.assert_allclose(r, [-1.0, -1.0])  # sqrt(4) * (image - (image + 0.5))
    assert image_residuals(model, target)(p).shape == (ROWS * COLS * 3,)


def test_fitted_residuals_is_a_function_of_the_internal_variables():
    model = ToyDirectionalModel()
    p0 = directional([0.2, 0.1, -2.0])
    target = model.image(directional(TRUE_DIRECTION))
    residuals, z0 = fitted_residuals(model, p0, target, select=select_light_direction(0))
    np.testing.assert_allclose(z0, 0.0, atol=1e-15)  # UnitDirection: the chart's centre
    np.testing.assert_allclose(residuals(z0), np.ravel(model.image(p0) - target), atol=1e-15)
    # One radian of theta turns the direction by one radian.
    moved = directional(UnitDirection().to_user(jnp.array([0.1, 0.0]), p0.lights[0].direction))
    assert abs(angle_between(moved.lights[0].direction, p0.lights[0].direction) - 0.1) < 1e-12
    np.testing.assert_allclose(residuals(jnp.array([0.1, 0.0])),
                               np.ravel(model.image(moved) - target), atol=1e-15)


# --- topology refresh ---------------------------------------------------------------------------


def test_start_two_topology_changes_away_converges():
    p0 = point([0.12, 0.5, 1.8])
    model = ToyPointModel.for_cell(cell_of(p0))
    assert model.cell == 0 and cell_of(point(TRUE_POSITION)) == 2
    checked = ToyPointModel.for_cell(2).checked
    events = []
    res = fit(
        model,
        p0,
        point_target(),
        select=select_light_position(0),
        solver=LM,
        callback=events.append,
    )
    assert res.topology_updates >= 2 and res.topology_stable and res.succeeded
    cells = [h.signature[1] for h in res.history]
    assert cells[0] == 0 and cells[-1] == 2 and len(set(cells)) >= 3
    # The first solve, extrapolating cell 0's formula, ended outside cell 0.
    assert float(res.history[0].value[0]) > CELL
    np.testing.assert_array_less(np.abs(np.asarray(res.value) - TRUE_POSITION), 1e-8)
    assert res.model.signature == ("toy-point", 2) and res.model.checked == checked + 1
    assert res.iterations == sum(h.steps for h in res.history)
    refreshes = [e for e in events if e.event == "refresh"]
    assert len(refreshes) == len(res.history)
    assert [e.topology_changed for e in refreshes] == [True] * res.topology_updates + [False]
    steps = [e for e in events if e.event == "step"]
    assert len(steps) == res.iterations and steps[-1].iterations == res.iterations


def test_max_refresh_exhausted_is_reported():
    p0 = point([0.12, 0.5, 1.8])
    res = fit_position(0, p0, solver=LM, max_refresh=0, throw=False)
    assert not res.topology_stable and not res.succeeded and res.topology_updates == 0
    assert res.model.signature != ("toy-point", 0)  # the topology at the returned estimate
    with pytest.raises(FitError, match="max_refresh=0"):
        fit_position(0, p0, solver=LM, max_refresh=0)


# --- solver outcomes ----------------------------------------------------------------------------


def test_throw_false_reports_failure_and_throw_true_raises():
    p0 = point([0.37, 0.5, 1.8])
    kw = dict(solver=LM, max_steps=1)
    res = fit_position(2, p0, throw=False, **kw)
    assert res.result == optx.RESULTS.nonlinear_max_steps_reached
    assert res.iterations == 1 and not res.succeeded
    with pytest.raises(FitError, match="maximum number of steps") as info:
        fit_position(2, p0, **kw)
    assert info.value.result.result == optx.RESULTS.nonlinear_max_steps_reached


def test_solver_api_chosen_from_type_and_bad_solver_rejected():
    p0 = point([0.37, 0.5, 1.8])
    for solver in (optx.GaussNewton(rtol=1e-12, atol=1e-12), optx.NonlinearCG(1e-10, 1e-10)):
        res = fit_position(2, p0, solver=solver, max_steps=2000)
        np.testing.assert_allclose(res.value, TRUE_POSITION, atol=1e-6)
    with pytest.raises(TypeError, match="Bisection"):
        fit_position(2, p0, solver=optx.Bisection(rtol=1e-3, atol=1e-3))


def test_bad_arguments_raise_with_the_bad_value():
    p0 = point([0.37, 0.5, 1.8])
    m = ToyPointModel.for_cell(2)
    with pytest.raises(ValueError, match=r"\(32, 32, 3\)"):
        fit(m, p0, np.zeros((16, 16, 3)), select=select_light_position(0))
    with pytest.raises(TypeError, match="PointLightParams"):
        fit(m, p0, point_target(), select=select_light_direction(0))
    with pytest.raises(ValueError, match="Positive"):
        fit(
            m,
            point(TRUE_POSITION, intensity=-1.0),
            point_target(),
            select=select_light_intensity(0),
        )
    with pytest.raises(ValueError, match="max_steps"):
        fit(m, p0, point_target(), select=select_light_position(0), max_steps=0)
    with pytest.raises(ValueError, match="no pixels"):
        fit(
            m,
            p0,
            point_target(),
            select=select_light_position(0),
            mask=np.zeros((ROWS, COLS), bool),
        )
    with pytest.raises(ValueError, match="out of range"):
        fit(m, p0, point_target(), select=select_light_position(3))


def test_repeated_fits_reuse_the_compiled_solve():
    p0 = point([0.37, 0.5, 1.8])
    model = ToyPointModel(2)  # a fresh object: nothing compiled for it yet
    kw = dict(select=select_light_position(0), solver=LM)
    first = fit(model, p0, point_target(), **kw)
    second = fit(model, point([0.36, 0.53, 1.9]), point_target(), **kw)
    assert first.compile_seconds > 0 and second.compile_seconds == 0
    np.testing.assert_allclose(second.value, TRUE_POSITION, atol=1e-8)


class ToyPointModelF32:
    """ToyPointModel's cell 2 computed in float32 throughout (no float64 constant leaks in)."""

    signature = ("toy-point-f32", 2)

    def image(self, params):
        light = params.lights[0]
        lx, ly, lz = light.position
        x, y, tint = X.astype(jnp.float32), Y.astype(jnp.float32), TINT.astype(jnp.float32)
        g = light.intensity / lz**2 * jnp.exp(-((x - lx) ** 2 + (y - ly) ** 2)
                                               / (2 * (0.06 * lz) ** 2))
        return g[..., None] * tint[None, None, :] + params.ambient

    def refresh(self, params):
        return self

    def check(self, params):
        pass


@pytest.mark.parametrize(
    "solver",
    [optx.LevenbergMarquardt(rtol=1e-5, atol=1e-5), optx.GaussNewton(rtol=1e-5, atol=1e-5),
     optx.BFGS(rtol=1e-5, atol=1e-5)],
    ids=["LM", "GN", "BFGS"],
)
def test_float32_model_fits_under_x64(solver):
    """A float32 model with jax_enable_x64 on (this suite's setting): optimistix's float64
    scalars used to promote part of the solver state (LM: a lineax structure mismatch; BFGS:
    a state leaf changing dtype between compiled steps). The solver now works in float64 and
    the model in float32; the answer comes back in float32."""
    f32 = lambda tree: jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float32), tree)
    model = ToyPointModelF32()
    target = model.image(f32(point(TRUE_POSITION)))
    assert target.dtype == jnp.float32
    res = fit(model, f32(point([0.37, 0.5, 1.8])), target, select=select_light_position(0),
              solver=solver, throw=False)
    assert res.succeeded, res.result
    assert res.value.dtype == jnp.float32
    assert np.all(np.isfinite(res.loss_history))
    # float32 rounding of a well-conditioned 3-parameter problem: ~1e-7 relative, 1e-4 allowed
    np.testing.assert_array_less(np.abs(np.asarray(res.value, np.float64) - TRUE_POSITION), 1e-4)


# --- many unknowns: the matrix-free path ------------------------------------------------------


def _table_problem(n, seed=0):
    rng = np.random.default_rng(seed)
    truth = 0.5 * rng.standard_normal((n, n))
    target = ToyTableModel().image(
        make_params(PointLightParams(jnp.ones(3), jnp.array(1.0)), tables=(truth,))
    )
    p0 = make_params(PointLightParams(jnp.ones(3), jnp.array(1.0)), tables=(np.zeros((n, n)),))
    return truth, target, p0


def _is_matrix_free(solver):
    return isinstance(solver.descent.linear_solver, lx.Normal) and isinstance(
        solver.descent.linear_solver.inner_solver, lx.CG
    )


def test_default_solver_picks_dense_lm_for_few_and_matrix_free_for_many():
    assert isinstance(default_solver(3), optx.LevenbergMarquardt)
    assert isinstance(default_solver(3).descent.linear_solver, lx.QR)
    assert _is_matrix_free(default_solver(32 * 32))
    assert _is_matrix_free(default_solver(40, n_residuals=10**7))
    with pytest.raises(ValueError, match="n_unknowns"):
        default_solver(0)


def test_bump_table_32x32_fitted_matrix_free():
    truth, target, p0 = _table_problem(32)
    res = fit(ToyTableModel(), p0, target, select=select_bump_table(0))
    assert _is_matrix_free(res.solver)
    np.testing.assert_array_less(np.abs(np.asarray(res.value) - truth), 1e-8)


def test_bump_table_256x256_never_forms_a_dense_jacobian():
    # 65,536 unknowns, 196,608 residuals: a dense float64 Jacobian would be 103 GB, far more
    # than this machine has, so finishing at all shows none is formed.
    truth, target, p0 = _table_problem(256, seed=1)
    assert target.size * truth.size * 8 > 1e11
    res = fit(ToyTableModel(), p0, target, select=select_bump_table(0))
    assert _is_matrix_free(res.solver)
    np.testing.assert_array_less(np.abs(np.asarray(res.value) - truth), 1e-7)


# --- Cramér–Rao ---------------------------------------------------------------------------------


def test_cramer_rao_matches_empirical_covariance():
    sigma, trials = 0.02, 120
    truth = point(TRUE_POSITION)
    model = ToyPointModel.for_cell(2)
    clean = np.asarray(model.image(truth))
    select = select_light_position(0)
    cov = np.asarray(cramer_rao(model, truth, select, sigma))
    rng = np.random.default_rng(7)
    solver = LM
    errors = []
    for _ in range(trials):
        target = clean + sigma * rng.standard_normal(clean.shape)
        res = fit(model, truth, target, select=select, solver=solver)
        errors.append(np.asarray(res.value) - TRUE_POSITION)
    errors = np.array(errors)
    empirical = np.cov(errors.T)
    # Each variance estimate from 120 samples has a relative spread of ~13% (seeded).
    np.testing.assert_allclose(np.diag(empirical), np.diag(cov), rtol=0.3)
    # Whitened squared errors average the dimension (3) if the bound is attained.
    mahalanobis = np.einsum("ni,ij,nj->n", errors, np.linalg.inv(cov), errors)
    assert abs(mahalanobis.mean() - 3) < 0.3 * 3


def test_cramer_rao_user_space_of_a_unit_direction_is_rank_two():
    model = ToyDirectionalModel()
    p = directional(TRUE_DIRECTION)
    cov_user = np.asarray(cramer_rao(model, p, select_light_direction(0), 0.01))
    cov_angles = np.asarray(cramer_rao(model, p, select_light_direction(0), 0.01, space="internal"))
    assert cov_user.shape == (3, 3) and cov_angles.shape == (2, 2)
    np.testing.assert_allclose(
        cov_user @ TRUE_DIRECTION, 0.0, atol=1e-14 * np.abs(cov_user).max() + 1e-20
    )
    # The chart is an isometry at its centre: total variance is the same in both spaces.
    np.testing.assert_allclose(np.trace(cov_user), np.trace(cov_angles), rtol=1e-10)


def test_cramer_rao_rejects_an_unidentifiable_selection():
    # The length of a directional light's direction does not change the image.
    model = ToyDirectionalModel()
    with pytest.raises(ValueError, match="singular"):
        cramer_rao(
            model,
            directional(TRUE_DIRECTION),
            select_light_direction(0),
            0.01,
            parameterisation=Identity(),
        )
