"""Mesh values and generators: topology, orientation, areas against closed forms."""

import math

import numpy as np
import pytest

from shellgrip.mesh import (
    Mesh,
    cylinder_patch_mesh,
    disk_mesh,
    dome_mesh,
    gripper_mesh,
    plate_mesh,
    sphere_patch_mesh,
    write_mesh,
)


def test_mesh_is_frozen_and_validated():
    m = plate_mesh(1.0, 1.0, 2, 2)
    with pytest.raises(ValueError):
        m.points[0, 0] = 1.0
    with pytest.raises(ValueError, match="index a vertex"):
        Mesh(np.zeros((3, 3)), [[0, 1, 5]])
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        Mesh(np.zeros((3, 2)), [[0, 1, 2]])


@pytest.mark.parametrize("pattern", ["alternating", "right", "left", "crossed"])
def test_plate_patterns_cover_the_area(pattern):
    m = plate_mesh(2.0, 1.0, 4, 3, pattern)
    assert m.triangle_areas().sum() == pytest.approx(2.0)
    assert np.allclose(m.triangle_normals(), [0, 0, 1])
    # Euler characteristic of a disk: V - E + F = 1
    assert m.n_points - len(m.edges) + m.n_triangles == 1


def test_dome_area_orientation_and_sets():
    R, theta, valve = 2.0, math.pi / 2, math.radians(2)
    m = dome_mesh(R, theta, 64, 16, valve)
    exact = 2 * math.pi * R**2 * (math.cos(valve) - math.cos(theta))
    assert m.triangle_areas().sum() == pytest.approx(exact, rel=3e-3)  # facets: O(h^2)
    c = m.points[m.triangles].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", m.triangle_normals(), c) > 0)  # outward
    base = m.node_sets["base"]
    assert len(base) == 64 and np.allclose(m.points[base, 2], 0.0, atol=1e-12)
    ang = np.unwrap(np.arctan2(m.points[base, 1], m.points[base, 0]))
    assert np.all(np.diff(ang) > 0) and abs(ang[0]) < 1e-12
    # a disk topologically (one hole at the pole, one base edge): V - E + F = 0
    assert m.n_points - len(m.edges) + m.n_triangles == 0


def test_gripper_is_closed_and_encloses_the_cap_volume():
    R = 1.0
    m, part = gripper_mesh(R, math.pi / 2, 48, 12, 8)
    assert len(m.boundary_edges) == 0
    p = m.points[m.triangles]
    V = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    assert V == pytest.approx(2 * math.pi / 3, rel=1e-2)  # hemisphere volume
    assert set(np.unique(part)) == {0, 1}
    # a sphere topologically: V - E + F = 2
    assert m.n_points - len(m.edges) + m.n_triangles == 2


def test_patches_and_disk():
    cyl = cylinder_patch_mesh(3.0, 2.0, 0.0, math.pi / 2, 8, 4)
    assert cyl.triangle_areas().sum() == pytest.approx(3.0 * math.pi / 2 * 2.0, rel=1e-2)
    sph = sphere_patch_mesh(1.0, 0.3, math.pi / 2, 0.0, math.pi / 2, 8, 8)
    assert sph.triangle_areas().sum() == pytest.approx(math.pi / 2 * math.cos(0.3), rel=1e-2)
    d = disk_mesh(1.0, 32, 6, normal_sign=-1.0)
    assert d.triangle_areas().sum() == pytest.approx(math.pi, rel=1e-2)
    assert np.allclose(d.triangle_normals(), [0, 0, -1])
    # grading: radial spacing at the centre / at the rim
    g = disk_mesh(1.0, 32, 6, grading=3.0)
    r = np.unique(np.round(np.linalg.norm(g.points[:, :2], axis=1), 12))
    assert len(r) == 7 and r[-1] == pytest.approx(1.0)
    assert (r[1] - r[0]) / (r[-1] - r[-2]) == pytest.approx(3.0)
    assert g.triangle_areas().sum() == pytest.approx(math.pi, rel=1e-2)
    with pytest.raises(ValueError, match="grading"):
        disk_mesh(1.0, 32, 6, grading=0.0)


def test_edge_graded_positions():
    from shellgrip.mesh.generators import _edge_graded

    pos = _edge_graded(1.0, 0.02, 0.1, 1.25)
    assert pos[0] == 0.0 and pos[-1] == pytest.approx(1.0, abs=1e-15)
    d = np.diff(pos)
    scale = d[0] / 0.02  # the one factor that makes the positions end at 1
    assert 0.9 < scale < 1.1
    ratio = d[1:] / d[:-1]
    assert np.all(ratio <= 1.25 + 1e-12) and np.all(ratio >= 1 - 1e-12)
    assert d.max() == pytest.approx(0.1 * scale)  # capped at the bulk spacing
    assert np.allclose(_edge_graded(1.0, 0.1, 0.1, 1.25), np.linspace(0, 1, 11))
    with pytest.raises(ValueError, match="growth"):
        _edge_graded(1.0, 0.02, 0.1, 0.9)
    with pytest.raises(ValueError, match="spacing"):
        _edge_graded(1.0, 0.2, 0.1, 1.2)


def test_coarsened_dome_and_disk_keep_square_cells_and_cover_the_surface():
    R, theta, valve = 1.0, math.pi / 2, math.radians(2)
    m = dome_mesh(R, theta, 128, 1, valve, pole=True, coarsening=4.0, growth=1.25)
    exact = 2 * math.pi * R**2 * (1.0 - math.cos(theta))
    assert m.triangle_areas().sum() == pytest.approx(exact, rel=1e-2)  # facets, bulk 32
    assert np.allclose(np.linalg.norm(m.points, axis=1), R)
    c = m.points[m.triangles].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", m.triangle_normals(), c) > 0)
    assert len(m.node_sets["base"]) == 128
    z, counts = np.unique(np.round(m.points[:, 2], 10), return_counts=True)
    assert counts[0] == 128 and np.all(np.diff(counts) <= 0)  # fewer nodes towards the pole
    # cells: base spacing 2 pi / 128 both ways; the coarsest ring about 4 times that
    s_base = 2 * math.pi / 128
    colat = np.arccos(z)  # from the base up
    assert colat[0] - colat[1] == pytest.approx(s_base, rel=0.1)
    assert np.diff(-colat).max() == pytest.approx(4 * s_base, rel=0.1)
    # far fewer nodes than the uniform mesh with the same base ring
    assert m.n_points < 0.4 * dome_mesh(R, theta, 128, 32, valve, pole=True).n_points
    d = disk_mesh(1.0, 128, 1, coarsening=4.0)
    assert d.triangle_areas().sum() == pytest.approx(math.pi, rel=5e-3)
    assert len(d.node_sets["rim"]) == 128 and np.allclose(d.triangle_normals(), [0, 0, 1])
    r, counts = np.unique(np.round(np.linalg.norm(d.points[:, :2], axis=1), 10),
                          return_counts=True)
    assert r[-1] - r[-2] == pytest.approx(4.0 / 128, rel=0.1)  # rim: n/4 rings' spacing
    assert np.all(np.diff(counts[1:]) >= 0)
    with pytest.raises(ValueError, match="coarsening"):
        disk_mesh(1.0, 32, 4, coarsening=0.5)


def test_coarsened_gripper_is_closed_with_the_equator_ring_shared():
    m, part = gripper_mesh(1.0, math.pi / 2, 96, 1, 1, coarsening=3.0, growth=1.3)
    assert len(m.boundary_edges) == 0
    assert m.n_points - len(m.edges) + m.n_triangles == 2
    assert len(m.node_sets["equator"]) == 96
    p = m.points[m.triangles]
    V = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    assert V == pytest.approx(2 * math.pi / 3, rel=1.5e-2)  # flat facets, bulk as N = 32


def test_write_vtu_roundtrip(tmp_path):
    import meshio

    m = dome_mesh(1.0, math.pi / 2, 16, 4)
    p = write_mesh(tmp_path / "d.vtu", m, cell_data={"thickness_m": np.ones(m.n_triangles)},
                   displacement=np.ones((m.n_points, 3)))
    back = meshio.read(p)
    assert back.points.shape == (m.n_points, 3)
    assert np.allclose(back.point_data["displacement"], 1.0)
    with pytest.raises(ValueError, match="point field"):
        write_mesh(tmp_path / "x.vtu", m, point_data={"bad": np.ones(3)})


def test_dome_valve_rings_refine_the_first_interval_only():
    """``pole_rings`` = 2 puts rings at 1/4 and 1/2 of the first meridional interval and
    leaves the other rings where they were; the surface is still covered (area) and
    every triangle keeps its orientation."""
    R, theta, valve = 0.025, math.pi / 2, math.radians(2.0)
    plain = dome_mesh(R, theta, 32, 12, valve)
    refined = dome_mesh(R, theta, 32, 12, valve, pole_rings=2)

    def colatitudes(m):
        return np.unique(np.round(np.arccos(m.points[:, 2] / R), 12))

    c0, c2 = colatitudes(plain), colatitudes(refined)
    assert len(c2) == len(c0) + 2
    d = c0[1] - c0[0]
    assert np.allclose(c2[1:3], c0[0] + d * np.array([0.25, 0.5]))
    assert np.allclose(np.delete(c2, [1, 2]), c0)
    exact = 2 * math.pi * R**2 * (math.cos(valve) - math.cos(theta))
    for m in (plain, refined):
        assert m.triangle_areas().sum() == pytest.approx(exact, rel=1e-2)  # facets: -0.63 %
        c = m.points[m.triangles].mean(axis=1)
        assert np.all(np.einsum("ij,ij->i", m.triangle_normals(), c) > 0)  # outward
        assert m.n_points - len(m.edges) + m.n_triangles == 0  # still one hole, one edge
    with pytest.raises(ValueError, match="pole_rings"):
        dome_mesh(R, theta, 32, 12, valve, pole_rings=-1)
