import numpy as np
import pytest

from demo_rl.geometry import (
    convex_decompose,
    ensure_ccw,
    find_self_intersection,
    is_convex,
    points_in_polygon,
    signed_area,
    triangulate,
)

L_SHAPE = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 4], [0, 4]], dtype=float)
U_SHAPE = np.array([[0, 0], [6, 0], [6, 6], [4, 6], [4, 2], [2, 2], [2, 6], [0, 6]], dtype=float)


def test_orientation_is_normalised() -> None:
    cw = L_SHAPE[::-1]
    assert signed_area(cw) < 0
    assert signed_area(ensure_ccw(cw)) == pytest.approx(7.0)


@pytest.mark.parametrize("poly, area", [(L_SHAPE, 7.0), (U_SHAPE, 28.0)])
def test_triangulation_and_decomposition_tile_the_polygon(poly: np.ndarray, area: float) -> None:
    for pieces in (triangulate(poly), convex_decompose(poly), convex_decompose(poly[::-1])):
        assert sum(signed_area(p) for p in pieces) == pytest.approx(area)
        assert all(is_convex(p) and signed_area(p) > 0 for p in pieces)
    assert len(convex_decompose(poly)) < len(triangulate(poly))


def test_decomposition_pieces_cover_inside_points_only(rng: np.random.Generator) -> None:
    pts = rng.uniform(0, 6, size=(500, 2))
    inside = points_in_polygon(pts, U_SHAPE)
    covered = np.zeros(len(pts), dtype=bool)
    for piece in convex_decompose(U_SHAPE):
        covered |= points_in_polygon(pts, piece)
    assert np.array_equal(inside, covered)


def test_self_intersection_is_found() -> None:
    bowtie = np.array([[0, 0], [2, 2], [2, 0], [0, 2]], dtype=float)
    assert find_self_intersection(bowtie) is not None
    assert find_self_intersection(L_SHAPE) is None
    assert find_self_intersection(U_SHAPE) is None
    spike = np.array([[0, 0], [4, 0], [2, 0], [2, 3]], dtype=float)
    assert find_self_intersection(spike) is not None


def test_compiled_decomposition_gives_the_python_pieces() -> None:
    """The compiled ear clipping and merging return numpy's pieces, vertex for vertex, on simple polygons from the
    generator's samplers and on random star-shaped ones with collinear and near-collinear runs."""
    from demo_rl.geometry import _convex_decompose_py, _is_convex_idx, ensure_ccw, is_convex, remove_duplicate_vertices
    from demo_rl.maps.generator import _sample_obstacle

    rng = np.random.default_rng(3)
    polys = [_sample_obstacle(rng, np.array([40.0, 40.0]), bool(i % 2), i % 3 == 0) for i in range(600)]
    for _ in range(600):
        k = int(rng.integers(4, 14))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.choice([2.0, 5.0, 5.0 + 1e-10, 9.0], size=k)
        polys.append(np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1).round(int(rng.integers(0, 12))))
    concave = 0
    for poly in polys:
        p = ensure_ccw(remove_duplicate_vertices(poly))
        if len(p) < 3:
            continue
        assert _is_convex_idx(p, np.arange(len(p)), len(p)) == is_convex(p)
        if is_convex(p):
            continue
        concave += 1
        fast, slow = convex_decompose(poly), _convex_decompose_py(p)
        assert len(fast) == len(slow)
        for a, b in zip(fast, slow, strict=True):
            assert a.shape == b.shape and np.array_equal(a, b)
    assert concave > 300
