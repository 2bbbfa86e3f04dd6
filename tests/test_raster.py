"""Tests of jaxshade.rendering.raster: exact sparse coverage vs shapely truth, gradients vs finite
differences of that truth, the sparse decomposition, static buckets, and the ssK mode.

Truth is always shapely: ``area(box(i, j, i+1, j+1) ∩ polygon)`` on the same (dtype-rounded)
vertices the rasterizer sees. Most cases share one set of static sizes so that one compilation
serves them all.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import shapely  # noqa: E402

from jaxshade.rendering.raster import (  # noqa: E402
    AbstractCoverage,
    ExactCoverage,
    Layer,
    SupersampledCoverage,
    bucket_size,
    count_slots,
    count_supersample_slots,
    coverage_image,
    dense_coverage_debug,
    exact_coverage,
    layer_from_rings,
    parse_coverage,
    supersampled_coverage,
    supersampled_ids,
)

H = W = 24
N_FRAG = 4
E_PAD = 96
N_SLOTS = 4096


def L(edges, edge_frag, n_frag=N_FRAG, h=H, w=W, n=N_SLOTS):
    """The :class:`Layer` of these edges with the tests' shared static sizes."""
    return Layer(edges, edge_frag, n_frag, h, w, n)


# ---------------------------------------------------------------------------------------------
# helpers


def star(rng, centre, r_lo, r_hi, n):
    """A random simple (star-shaped, usually concave) polygon."""
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    rad = rng.uniform(r_lo, r_hi, n)
    return np.stack([centre[0] + rad * np.cos(ang), centre[1] + rad * np.sin(ang)], 1)


def layer(polys, rng=None, dtype=np.float64, e_pad=E_PAD):
    """(xy, edges, edge_frag, rounded shapely polygons) for a list of shapely polygons.

    Ring orientation is randomised per fragment (consistently within it), as the renderer may
    hand either orientation.
    """
    xs, rings_all, off = [], [], 0
    rounded = []
    for p in polys:
        p = shapely.geometry.polygon.orient(p, 1.0)
        flip = rng is not None and rng.uniform() < 0.5
        rings = []
        coords_f = []
        for ring in [p.exterior, *p.interiors]:
            c = np.asarray(ring.coords)[:-1].astype(dtype)
            if flip:
                c = c[::-1]
            xs.append(c)
            coords_f.append(c.astype(np.float64))
            rings.append(list(range(off, off + len(c))))
            off += len(c)
        rings_all.append(rings)
        rounded.append(shapely.Polygon(coords_f[0], coords_f[1:]))
    lay = layer_from_rings(rings_all, H, W, pad_to=e_pad)
    return np.concatenate(xs), lay.edges, lay.edge_frag, rounded


def truth(polys, h=H, w=W):
    """shapely areas: (F, h, w)."""
    jj, ii = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    boxes = shapely.box(ii, jj, ii + 1, jj + 1)
    return np.stack([shapely.area(shapely.intersection(boxes, p)) for p in polys])


@eqx.filter_jit
def _exact(xy, edges, edge_frag):
    return exact_coverage(L(edges, edge_frag), xy)


V_PAD = 64


def pad_vertices(xy, n=V_PAD):
    """Pad the vertex array to a fixed length so that one compilation serves many cases."""
    return np.pad(xy, ((0, max(n - len(xy), 0)), (0, 0)))


def run_exact(xy, edges, edge_frag):
    return _exact(jnp.asarray(pad_vertices(xy)), jnp.asarray(edges), jnp.asarray(edge_frag))


def entries_dense(cov, n_frag=N_FRAG, h=H, w=W):
    """(F, h, w) coverage from the sparse entries plus interior (checks uniqueness too)."""
    f = np.asarray(cov.cell_frag)
    r, c = np.asarray(cov.cell_row), np.asarray(cov.cell_col)
    v = np.asarray(cov.cell_cov, dtype=np.float64)
    live = f >= 0
    keys = f[live] * h * w + r[live] * w + c[live]
    assert len(np.unique(keys)) == len(keys), "a (fragment, pixel) pair has two entries"
    out = np.zeros((n_frag, h, w))
    np.add.at(out, (f[live], r[live], c[live]), v[live])
    inter = np.asarray(cov.interior)
    for k in range(n_frag):
        out[k] += inter == k
    return out


def split_polygon(p, a, b):
    """p cut by the line through a and b into its two sides (shared edge by shapely roundoff)."""
    d = np.subtract(b, a) / np.linalg.norm(np.subtract(b, a))
    n = np.array([-d[1], d[0]])
    big = 1e3
    a = np.asarray(a)
    half = shapely.Polygon([a - big * d, a + big * d, a + big * d + big * n, a - big * d + big * n])
    return [g for g in (p.intersection(half), p.difference(half)) if not g.is_empty]


def polys_of(g):
    return list(g.geoms) if hasattr(g, "geoms") else [g]


def _case_random(rng):
    outer = star(rng, rng.uniform(6, 18, 2), 4, 10, 9)
    p = shapely.Polygon(outer)
    if not p.is_valid:
        p = p.buffer(0)
    hole = shapely.Polygon(star(rng, np.asarray(p.representative_point().coords[0]), 0.8, 2, 5))
    if p.geom_type != "Polygon":
        p = max(p.geoms, key=lambda g: g.area)
    with_hole = shapely.Polygon(p.exterior.coords, [hole.exterior.coords])
    if hole.is_valid and p.contains(hole.buffer(0.1)) and with_hole.is_valid:
        p = with_hole
    return [p]


def _case_split(rng):
    p = _case_random(rng)[0]
    c = np.asarray(p.centroid.coords[0])
    parts = split_polygon(p, c, c + rng.normal(size=2))
    out = [q for g in parts for q in polys_of(g) if isinstance(q, shapely.Polygon)]
    return out[:N_FRAG]


CASES = {
    "concave_hole": lambda rng: _case_random(rng),
    "split_shared_edge": _case_split,
    "partly_off_image": lambda rng: [shapely.Polygon(star(rng, (-2.0, 20.0), 5, 12, 8))],
    "entirely_off_image": lambda rng: [
        shapely.Polygon([(30, 2), (40, 5), (35, 9)]),
        shapely.Polygon([(-9, -9), (-2, -8), (-5, -1)]),
    ],
    "huge_covering": lambda rng: [shapely.Polygon([(-900, -700), (1000, -500), (30, 2000)])],
    "huge_crossing": lambda rng: [shapely.Polygon([(-900, 5.5), (900, 17.3), (5, 1500)])],
    "tiny_in_pixel": lambda rng: [
        shapely.Polygon([(5.2, 7.1), (5.7, 7.3), (5.4, 7.9)]),
        shapely.Polygon([(9.01, 3.01), (9.02, 3.01), (9.01, 3.03)]),
    ],
    "grid_aligned": lambda rng: [
        shapely.box(3, 4, 11, 9),
        shapely.box(11, 4, 15, 20),
        shapely.box(0, 0, 24, 2),
    ],
    "corners_diag": lambda rng: [
        shapely.Polygon([(2, 2), (10, 6), (6, 14)]),
        shapely.Polygon([(10, 6), (20, 6), (20, 16), (6, 14)]),
    ],
    "square_in_triangles": lambda rng: [
        shapely.Polygon([(4.5, 3.25), (19.75, 3.25), (12.0, 11.0)]),
        shapely.Polygon([(19.75, 3.25), (19.75, 18.5), (12.0, 11.0)]),
        shapely.Polygon([(19.75, 18.5), (4.5, 18.5), (12.0, 11.0)]),
        shapely.Polygon([(4.5, 18.5), (4.5, 3.25), (12.0, 11.0)]),
    ],
    "image_border": lambda rng: [shapely.box(0, 0, 24, 24)],
}


def case(name, seed, dtype=np.float64):
    rng = np.random.default_rng(seed)
    polys = CASES[name](rng)
    return layer(polys, rng, dtype)


# ---------------------------------------------------------------------------------------------
# exactness


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("seed", [0, 1])
def test_exact_matches_shapely_float64(name, seed):
    xy, edges, edge_frag, polys = case(name, seed)
    assert count_slots(L(edges, edge_frag), xy) <= N_SLOTS
    cov = run_exact(xy, edges, edge_frag)
    assert not bool(cov.overflow)
    t = truth(polys)
    got = entries_dense(cov)[: len(polys)]
    assert np.abs(got - t).max() <= 1e-12
    img = np.asarray(cov.image())
    assert np.abs(img - t.sum(0)).max() <= 1e-12
    window = shapely.box(0, 0, W, H)
    assert img.sum() == pytest.approx(sum(p.intersection(window).area for p in polys), abs=1e-10)
    # every pixel with a fractional part of a fragment has an entry for that fragment
    frac = (t > 1e-9) & (t < 1 - 1e-9)
    has = np.zeros_like(frac)
    live = np.asarray(cov.cell_frag) >= 0
    has[
        np.asarray(cov.cell_frag)[live],
        np.asarray(cov.cell_row)[live],
        np.asarray(cov.cell_col)[live],
    ] = True
    assert not np.any(frac & ~has[: len(polys)])


@pytest.mark.long
@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-12), (np.float32, 1e-5)])
def test_fuzz_split_layers(dtype, tol):
    """Many random concave polygons with holes, cut into fragments sharing an edge."""
    worst = 0.0
    for seed in range(100, 160):
        xy, edges, edge_frag, polys = case("split_shared_edge", seed, dtype)
        cov = run_exact(xy.astype(dtype), edges, edge_frag)
        worst = max(worst, float(np.abs(entries_dense(cov)[: len(polys)] - truth(polys)).max()))
    assert worst <= tol


def test_square_split_into_triangles_covers_exactly_one():
    xy, edges, edge_frag, polys = case("square_in_triangles", 0)
    img = np.asarray(run_exact(xy, edges, edge_frag).image())
    inside = truth([shapely.box(4.5, 3.25, 19.75, 18.5)])[0]
    assert np.abs(img - inside).max() <= 1e-12
    assert np.abs(img[5:17, 6:18] - 1.0).max() <= 1e-12


@pytest.mark.parametrize(
    "name",
    [
        "concave_hole",
        "split_shared_edge",
        "grid_aligned",
        "square_in_triangles",
        "partly_off_image",
        "tiny_in_pixel",
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_exact_matches_shapely_float32(name, seed):
    xy, edges, edge_frag, polys = case(name, seed, np.float32)
    cov = run_exact(xy.astype(np.float32), edges, edge_frag)
    assert cov.cell_cov.dtype == jnp.float32
    t = truth(polys)
    assert np.abs(entries_dense(cov)[: len(polys)] - t).max() <= 1e-5
    assert np.abs(np.asarray(cov.image(), np.float64) - t.sum(0)).max() <= 1e-5


@pytest.mark.long
def test_float32_64x64():
    rng = np.random.default_rng(7)
    p = shapely.Polygon(star(rng, (32, 32), 10, 30, 14)).buffer(0)
    polys = [q for g in split_polygon(p, (30, 30), (40, 47)) for q in polys_of(g)]
    xy, edges, edge_frag, polys = layer(polys, rng, np.float32)
    n = bucket_size(count_slots(L(edges, edge_frag, len(polys), 64, 64), xy))
    cov = exact_coverage(L(edges, edge_frag, len(polys), 64, 64, n), jnp.asarray(xy))
    t = truth(polys, 64, 64)
    assert np.abs(entries_dense(cov, len(polys), 64, 64) - t).max() <= 1e-5


@pytest.mark.parametrize("seed", [0, 3])
def test_weighted_decomposition_equals_dense(seed):
    xy, edges, edge_frag, polys = case("split_shared_edge", seed)
    cov = run_exact(xy, edges, edge_frag)
    s = np.random.default_rng(seed).normal(size=(N_FRAG, H, W))
    got = np.asarray(cov.weighted_dense(jnp.asarray(s)))
    dense = np.asarray(
        dense_coverage_debug(L(jnp.asarray(edges), jnp.asarray(edge_frag)), jnp.asarray(xy))
    )
    assert np.abs(dense[: len(polys)] - truth(polys)).max() <= 1e-12  # the helper is honest
    assert np.abs(got - (dense * s).sum(0)).max() <= 1e-12


# ---------------------------------------------------------------------------------------------
# gradients


def _truth_loss(xy, rings_per_frag, wts):
    polys = [shapely.Polygon(xy[r[0]], [xy[h] for h in r[1:]]) for r in rings_per_frag]
    return float((truth(polys) * wts[: len(polys)]).sum())


def _rings_of(edges, edge_frag):
    out = []
    for f in range(int(edge_frag.max()) + 1):
        es = edges[edge_frag == f]
        rings, start = [], 0
        for i, (_, b) in enumerate(es):
            if b == es[start, 0]:
                rings.append(es[start : i + 1, 0])
                start = i + 1
        out.append(rings)
    return out


@pytest.mark.parametrize(
    "name,seed",
    [("concave_hole", 0), ("split_shared_edge", 1), ("partly_off_image", 2), ("huge_crossing", 0)],
)
def test_grad_matches_finite_differences_of_truth(name, seed):
    xy, edges, edge_frag, polys = case(name, seed)
    rings = _rings_of(edges, edge_frag)
    wts = np.random.default_rng(seed + 10).uniform(0.5, 1.5, size=(N_FRAG, H, W))
    w_img = wts[0]  # layer image weights (one weight per pixel)

    g = grad_image(xy, edges, edge_frag, w_img)[1]
    h = 1e-6
    fd = np.zeros_like(xy)
    for v in range(xy.shape[0]):
        for d in range(2):
            xp, xm = xy.copy(), xy.copy()
            xp[v, d] += h
            xm[v, d] -= h
            lp = _truth_loss(xp, rings, np.broadcast_to(w_img, wts.shape))
            lm = _truth_loss(xm, rings, np.broadcast_to(w_img, wts.shape))
            fd[v, d] = (lp - lm) / (2 * h)
    assert np.all(np.isfinite(g))
    assert np.abs(g - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1.0)
    assert np.abs(fd).max() > 1e-3  # the check is not vacuous


@eqx.filter_jit
def _grad_image(xy, edges, edge_frag, wts):
    def loss(p):
        cov = exact_coverage(L(edges, edge_frag), p)
        return jnp.sum(cov.image() * wts)

    return jax.value_and_grad(loss)(xy)


def grad_image(xy, edges, edge_frag, wts):
    """(Σ_p w_p c_p, its gradient in xy), sharing one compilation per dtype."""
    n = len(xy)
    val, g = _grad_image(
        jnp.asarray(pad_vertices(xy)),
        jnp.asarray(edges),
        jnp.asarray(edge_frag),
        jnp.asarray(wts, dtype=xy.dtype),
    )
    return float(val), np.asarray(g)[:n]


DEGENERATE = {
    "zero_length_edge": [(3.0, 3.0), (9.0, 3.5), (9.0, 3.5), (6.0, 9.0)],
    "vertex_on_corners": [(2.0, 2.0), (10.0, 2.0), (10.0, 10.0), (2.0, 10.0)],
    "grid_line_edges": [(4.0, 5.0), (12.0, 5.0), (12.0, 5.0 + 1e-300), (4.0, 13.0)],
    "nearly_vertical": [(7.0, 1.5), (7.0 + 1e-13, 20.5), (1.0, 12.0)],
    "corner_diagonal": [(3.0, 3.0), (8.0, 8.0), (3.0, 8.0)],
    "off_image_axis": [(-4.0, -3.0), (30.0, -3.0), (30.0, 0.0), (-4.0, 0.0)],
}


@pytest.mark.parametrize("name", sorted(DEGENERATE))
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_grad_finite_in_degenerate_cases(name, dtype):
    pts = np.asarray(DEGENERATE[name], dtype=dtype)
    lay = layer_from_rings([[list(range(len(pts)))]], H, W, pad_to=E_PAD)
    wts = jnp.asarray(np.random.default_rng(0).uniform(size=(H, W)), dtype)

    def loss(p):
        cov = exact_coverage(L(jnp.asarray(lay.edges), jnp.asarray(lay.edge_frag)), p)
        return jnp.sum(cov.image() * wts)

    val, g = jax.value_and_grad(loss)(jnp.asarray(pts))
    assert np.isfinite(float(val))
    assert np.all(np.isfinite(np.asarray(g)))
    area = shapely.Polygon(pts.astype(np.float64)).intersection(shapely.box(0, 0, W, H)).area
    img = coverage_image(L(jnp.asarray(lay.edges), jnp.asarray(lay.edge_frag)), jnp.asarray(pts))
    assert float(img.sum()) == pytest.approx(area, abs=1e-4 if dtype == np.float32 else 1e-12)


def test_grad_on_grid_lines_is_exact_where_the_loss_is_smooth():
    """Edges on grid lines and vertices on pixel corners: where the weights are constant across
    the grid lines involved the loss is smooth, and its gradient must match the truth's FD."""
    pts = np.array([(2.0, 2.0), (10.0, 2.0), (10.0, 10.0), (2.0, 10.0)])
    lay = layer_from_rings([[[0, 1, 2, 3]]], H, W, pad_to=E_PAD)
    rings = [[np.arange(4)]]
    wts = np.ones((H, W))
    wts[:, 6] = 2.0  # varies only along a column the square's edges do not sit on
    wts[14:, :] = 0.5
    g = grad_image(pts, lay.edges, lay.edge_frag, wts)[1]
    h = 1e-6
    for v in range(4):
        for d in range(2):
            xp, xm = pts.copy(), pts.copy()
            xp[v, d] += h
            xm[v, d] -= h
            fd = (_truth_loss(xp, rings, wts[None]) - _truth_loss(xm, rings, wts[None])) / (2 * h)
            assert abs(g[v, d] - fd) <= 1e-6, (v, d, g[v, d], fd)


def test_coverage_is_continuous_across_cell_changes():
    """Moving a vertex across a grid line (and onto a pixel corner) changes coverage by O(h)."""
    base = np.array([(3.3, 2.7), (10.0, 6.0), (4.1, 12.2)])
    lay = layer_from_rings([[[0, 1, 2]]], H, W, pad_to=E_PAD)
    imgs = []
    for dx, dy in [(-1e-9, 0), (0, 0), (1e-9, 0), (0, -1e-9), (1e-9, 1e-9)]:
        p = base.copy()
        p[1] += (dx, dy)
        imgs.append(np.asarray(run_exact(p, lay.edges, lay.edge_frag).image()))
    for im in imgs[1:]:
        assert np.abs(im - imgs[0]).max() <= 1e-8


def test_gradient_is_continuous_across_cell_changes():
    """The vertex moves from one pixel to the next: the gradient barely changes."""
    base = np.array([(3.3, 2.7), (10.0, 6.4), (4.1, 12.2), (1.2, 8.8)])
    lay = layer_from_rings([[[0, 1, 2, 3]]], H, W, pad_to=E_PAD)
    wts = np.random.default_rng(2).uniform(0.5, 1.5, size=(H, W))
    grads = []
    for dx in (-1e-8, 1e-8):
        p = base.copy()
        p[1, 0] += dx
        grads.append(grad_image(p, lay.edges, lay.edge_frag, wts)[1])
    assert np.abs(grads[0] - grads[1]).max() <= 1e-6 * np.abs(grads[0]).max()
    assert np.abs(grads[0]).max() > 0.1


# ---------------------------------------------------------------------------------------------
# static shapes, buckets, overflow


def test_jit_compiles_once_per_bucket():
    traces = []

    @jax.jit
    def f(xy, edges, edge_frag):
        traces.append(1)  # runs only while tracing
        return exact_coverage(L(edges, edge_frag), xy).image().sum()

    for seed in range(3):
        xy, edges, edge_frag, _ = case("concave_hole", seed)
        xy = np.pad(xy, ((0, 64 - len(xy)), (0, 0)))  # vertices padded to a bucket as well
        f(jnp.asarray(xy), jnp.asarray(edges), jnp.asarray(edge_frag)).block_until_ready()
    assert len(traces) == 1
    xy, edges, edge_frag, _ = case("concave_hole", 0)
    xy = np.pad(xy, ((0, 128 - len(xy)), (0, 0)))  # another bucket: one more trace
    f(jnp.asarray(xy), jnp.asarray(edges), jnp.asarray(edge_frag))
    assert len(traces) == 2


def test_bucket_ladder():
    sizes = [bucket_size(n) for n in range(0, 3000)]
    assert sizes[0] == 16 and bucket_size(17) == 20 and bucket_size(33) == 40
    assert all(b >= n for n, b in enumerate(sizes))
    assert all(b <= max(16, 1.25 * n) for n, b in enumerate(sizes) if n > 0)
    assert len(set(sizes)) < 40  # few distinct buckets: few compilations
    with pytest.raises(ValueError, match="-1"):
        bucket_size(-1)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_count_slots_bounds_traced_need(dtype):
    for name in sorted(CASES):
        for seed in range(2):
            xy, edges, edge_frag, _ = case(name, seed, dtype)
            cov = run_exact(xy.astype(dtype), edges, edge_frag)
            assert int(cov.needed) <= count_slots(L(edges, edge_frag), xy), name


def test_work_grows_with_edge_length_not_area():
    """Scaling a polygon and the image by 8 multiplies the slots by about 8, not 64."""
    rng = np.random.default_rng(3)
    pts = star(rng, (12, 12), 5, 10, 12)
    lay = layer_from_rings([[list(range(12))]], 24, 24)
    n1 = count_slots(lay, pts)
    n8 = count_slots(L(lay.edges, lay.edge_frag, 1, 192, 192), pts * 8)
    assert 6 * n1 <= n8 <= 10 * n1


def test_overflow_is_reported_never_silent():
    xy, edges, edge_frag, _ = case("concave_hole", 0)
    need = count_slots(L(edges, edge_frag), xy)
    small = need // 2
    lay = L(jnp.asarray(edges), jnp.asarray(edge_frag), n=small)
    f = jax.jit(exact_coverage, static_argnames="throw")
    cov = f(lay, jnp.asarray(xy), throw=False)
    assert bool(cov.overflow) and int(cov.needed) > small
    with pytest.raises(RuntimeError, match="n_slots"):
        f(lay, jnp.asarray(xy), throw=True).cell_cov.block_until_ready()
    # the strategy the renderer calls honours throw=False: a value, not an error
    quiet = ExactCoverage(throw=False).layer_coverage(lay, jnp.asarray(xy))
    assert bool(quiet.overflow)
    assert int(ExactCoverage().needed(lay, jnp.asarray(xy))) == int(cov.needed)
    # needed traces only the slot count (exact_needed): the same number with room to spare
    roomy = L(jnp.asarray(edges), jnp.asarray(edge_frag), n=2 * need)
    full = f(roomy, jnp.asarray(xy), throw=False)
    assert not bool(full.overflow)
    assert int(ExactCoverage().needed(roomy, jnp.asarray(xy))) == int(full.needed)


# ---------------------------------------------------------------------------------------------
# ssK


def test_supersampled_ids_match_shapely_contains():
    xy, edges, edge_frag, polys = case("split_shared_edge", 4)
    k = 4
    assert count_supersample_slots(L(edges, edge_frag), xy, k) <= SS_SLOTS
    ids = np.asarray(_ss(jnp.asarray(xy), jnp.asarray(edges), jnp.asarray(edge_frag), k).ids)
    assert ids.shape == (H * k, W * k)
    sy, sx = np.meshgrid((np.arange(H * k) + 0.5) / k, (np.arange(W * k) + 0.5) / k, indexing="ij")
    pts = shapely.points(sx, sy)
    want = np.full(ids.shape, -1)
    near = np.zeros(ids.shape, bool)
    for f, p in enumerate(polys):
        want[shapely.contains(p, pts)] = f
        near |= shapely.distance(p.boundary, pts) < 1e-9
    assert np.all((ids == want) | near)
    assert np.sum(want >= 0) > 100


SS_SLOTS = 8192


@jax.jit(static_argnums=3)
def _ss(xy, edges, edge_frag, k):
    return supersampled_coverage(L(edges, edge_frag, n=SS_SLOTS), xy, k)


def test_supersampled_error_shrinks_with_k():
    rng = np.random.default_rng(5)
    polys = [shapely.Polygon(star(rng, (12, 12), 5, 11, 11))]
    xy, edges, edge_frag, polys = layer(polys, rng)
    exact = truth(polys).sum(0)
    ks = np.array([1, 2, 4])
    errs = []
    for k in ks:
        assert count_supersample_slots(L(edges, edge_frag), xy, int(k)) <= SS_SLOTS
        img = _ss(jnp.asarray(xy), jnp.asarray(edges), jnp.asarray(edge_frag), int(k)).image()
        errs.append(np.abs(np.asarray(img) - exact).mean())
    slope = np.polyfit(np.log(ks), np.log(errs), 1)[0]
    assert slope < -0.8, (errs, slope)


def test_supersampled_default_slots_are_the_worst_case():
    """Without a counted n_slots the ssK mode still drops nothing (static worst case)."""
    xy, edges, edge_frag, _ = case("split_shared_edge", 4)
    args = (jnp.asarray(xy), jnp.asarray(edges), jnp.asarray(edge_frag))
    want = np.asarray(_ss(*args, 4).ids)
    got = jax.jit(supersampled_ids, static_argnums=2)(L(args[1], args[2], n=1), args[0], 4)
    np.testing.assert_array_equal(np.asarray(got), want)


def test_supersampled_gradient_is_zero():
    xy, edges, edge_frag, _ = case("concave_hole", 0)
    strategy = SupersampledCoverage(2)
    lay = strategy.sized(L(jnp.asarray(edges), jnp.asarray(edge_frag)), xy)
    assert lay.n_slots == bucket_size(count_supersample_slots(lay, xy, 2))
    g = jax.grad(lambda p: strategy.layer_coverage(lay, p).image().sum())(jnp.asarray(xy))
    assert np.all(np.asarray(g) == 0)


# ---------------------------------------------------------------------------------------------
# strategies and helpers


def test_parse_coverage_and_strategies():
    assert isinstance(parse_coverage("exact"), ExactCoverage)
    s = parse_coverage("ss4")
    assert isinstance(s, SupersampledCoverage) and s.k == 4
    assert isinstance(s, AbstractCoverage)
    for bad in ["ss0", "ss", "ssx", "Exact", "ss-2", "ss4 "]:
        with pytest.raises(ValueError, match="coverage mode"):
            parse_coverage(bad)
    with pytest.raises(ValueError, match="k must be"):
        SupersampledCoverage(0)
    with pytest.raises(TypeError):
        parse_coverage(4)


def test_strategy_results_agree_on_interface():
    xy, edges, edge_frag, polys = case("split_shared_edge", 2)
    t = truth(polys)
    s = np.random.default_rng(0).normal(size=(N_FRAG, H, W))
    out = {}
    for strat in [ExactCoverage(), SupersampledCoverage(8)]:
        n = strat.sized(L(edges, edge_frag), xy).n_slots

        @jax.jit
        def run(xy, edges, edge_frag, s):
            res = strat.layer_coverage(L(edges, edge_frag, n=n), xy)  # noqa: B023
            return res.weighted_dense(s)

        out[type(strat).__name__] = np.asarray(
            run(jnp.asarray(xy), jnp.asarray(edges), jnp.asarray(edge_frag), jnp.asarray(s))
        )
    want = (t * s[: len(polys)]).sum(0)
    assert np.abs(out["ExactCoverage"] - want).max() <= 1e-12
    assert 0 < np.abs(out["SupersampledCoverage"] - want).max() <= 0.3


def test_layer_from_rings_builds_closed_padded_rings():
    lay = layer_from_rings([[[0, 1, 2, 3], [6, 5, 4]], [[7, 8, 9]]], H, W)
    n = 10
    assert lay.n_frag == 2 and lay.edges.shape == (16, 2)
    np.testing.assert_array_equal(lay.edges[:4], [[0, 1], [1, 2], [2, 3], [3, 0]])
    np.testing.assert_array_equal(lay.edges[4:7], [[6, 5], [5, 4], [4, 6]])
    np.testing.assert_array_equal(lay.edge_frag[:n], [0] * 7 + [1] * 3)
    assert np.all(lay.edge_frag[n:] == -1)
    with pytest.raises(ValueError, match="fragment 0 ring 1"):
        layer_from_rings([[[0, 1, 2], [3, 4]]], H, W)
    with pytest.raises(ValueError, match="negative"):
        layer_from_rings([[[0, -1, 2]]], H, W)
    with pytest.raises(TypeError, match="integer"):
        layer_from_rings([[[0.0, 1.0, 2.0]]], H, W)
    with pytest.raises(ValueError, match="pad_to"):
        layer_from_rings([[[0, 1, 2]]], H, W, pad_to=2)


def test_bad_arguments_raise():
    xy, edges, edge_frag, _ = case("concave_hole", 0)
    with pytest.raises(ValueError, match="xy must have shape"):
        exact_coverage(L(edges, edge_frag, 1, n=64), jnp.zeros((5, 3)))
    with pytest.raises(ValueError, match="height"):
        exact_coverage(L(edges, edge_frag, 1, 0, W, 64), jnp.asarray(xy))
    with pytest.raises(ValueError, match="n_slots"):
        exact_coverage(L(edges, edge_frag, 1, H, W, 2.5), jnp.asarray(xy))
    with pytest.raises(ValueError, match="edge_frag"):
        exact_coverage(L(edges, edge_frag[:-1], 1, n=64), jnp.asarray(xy))
    with pytest.raises(TypeError, match="floating"):
        exact_coverage(L(edges, edge_frag, 1, n=64), jnp.asarray(xy).astype(jnp.int32))
