"""FOV footprints built on a grid: membership, rings and disjoint cross sections."""

import math

import numpy as np
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.ism.disc import FootprintDisc
from occgrid_ism.ism.footprint import Footprint
from occgrid_ism.ism.plan import ism_groups
from occgrid_ism.model.sensor_model import SensorModel
import pytest

SPEC = GridSpec(0.02, 300, 400, -3.0, -1.0)


def _model(fov_deg=15.0, r_min=0.05, r_max=5.0):
    return SensorModel(math.radians(fov_deg), 0.95, 0.02, 0.01, r_max + 0.5, 0.05, r_min, r_max)


def _centres(footprint):
    x, y = SPEC.cell_centers()
    return x.reshape(-1)[footprint.cells], y.reshape(-1)[footprint.cells]


@pytest.mark.parametrize('pose', [(0.0, 0.0, math.pi / 2), (0.3, 1.0, 0.7), (-2.95, 6.9, -1.0),
                                  (2.99, -0.99, 2.5)])
@pytest.mark.parametrize('fov_deg', [3.0, 15.0, 48.0])
def test_cells_inside_fov_and_range_only_and_rings_disjoint(pose, fov_deg):
    model = _model(fov_deg)
    fp = Footprint.from_grid(SPEC, pose, model)
    x, y = _centres(fp)
    r = np.hypot(x - pose[0], y - pose[1])
    bearing = (np.arctan2(y - pose[1], x - pose[0]) - pose[2] + np.pi) % (2 * np.pi) - np.pi
    assert np.all(r >= model.r_min) and np.all(r <= model.r_max)
    assert np.all(np.abs(bearing) <= model.fov / 2 + 1e-12)
    np.testing.assert_allclose(fp.bearing, bearing, atol=1e-12)
    assert np.unique(fp.cells).size == len(fp)

    # Every grid cell whose centre is in the FOV and in range is included.
    gx, gy = SPEC.cell_centers()
    gr = np.hypot(gx - pose[0], gy - pose[1])
    gb = (np.arctan2(gy - pose[1], gx - pose[0]) - pose[2] + np.pi) % (2 * np.pi) - np.pi
    expected = np.sum((gr >= model.r_min) & (gr <= model.r_max) & (np.abs(gb) <= model.fov / 2))
    assert len(fp) == expected

    for ring in np.unique(fp.ring):
        sel = fp.ring == ring
        lo, hi = fp.cs_lo[sel], fp.cs_hi[sel]
        order = np.argsort(lo)
        assert np.all(lo[order][1:] >= hi[order][:-1] - 1e-12), 'overlapping cross sections'
        assert np.all(lo >= -model.fov / 2) and np.all(hi <= model.fov / 2)
        if fp.ring_range[ring] > 1.0:
            # Far enough for the ring to be a contiguous arc of cells: disjoint and gap-free,
            # so PD of the whole ring is the chi-mass of the arc it covers.
            whole = model.detection_mass(lo.min(), hi.max())
            assert fp.detection_mass(model)[sel].sum() == pytest.approx(whole, abs=1e-9)


def test_full_ring_far_from_the_sensor_holds_about_pd_max():
    model = _model(15.0)
    fp = Footprint.from_grid(SPEC, (0.0, 0.0, math.pi / 2), model)
    mass = np.bincount(fp.ring, fp.detection_mass(model))
    far = mass[int(3.0 / 0.02):int(4.5 / 0.02)]
    # "About" PD_max: the arc from the FOV edge to the first cell centre inside it is missing.
    np.testing.assert_allclose(far, model.pd_max, atol=0.01)
    assert np.all(far <= model.pd_max + 1e-12)


def test_ring_width_sets_the_range_bins():
    model = _model(15.0)
    fine = Footprint.from_grid(SPEC, (0.0, 0.0, math.pi / 2), model)
    coarse = Footprint.from_grid(SPEC, (0.0, 0.0, math.pi / 2), model, ring_width=0.1)
    assert len(fine) == len(coarse)
    assert np.unique(coarse.ring).size < np.unique(fine.ring).size / 4
    assert coarse.ring_range[1] == pytest.approx(0.15)


def test_fov_off_the_grid_is_empty():
    fp = Footprint.from_grid(SPEC, (50.0, 50.0, 0.0), _model())
    assert len(fp) == 0


def test_direct_construction_checks_shapes():
    with pytest.raises(ValueError, match='ring'):
        Footprint([0, 1], [0], [0.0, 0.0], [0, 0], [0, 0], [1.0])
    with pytest.raises(ValueError, match='ring indices'):
        Footprint([0], [3], [0.0], [0.0], [0.0], [1.0])


@pytest.mark.parametrize('seed', range(40))
def test_disc_sector_rings_equal_those_of_its_footprint(seed):
    """The disc's shortcut (edges only) gives the groups ism_groups finds cell by cell."""
    rng = np.random.default_rng(seed)
    fov = math.radians(rng.uniform(2, 180))
    model = SensorModel(fov, 0.95, 0.02, 0.005, 3.5, 0.05, rng.uniform(0, 0.3), 3.0)
    disc = FootprintDisc(0.02, (rng.choice([0.0, 0.5]), rng.choice([0.0, 0.5])), model.r_min,
                         model.r_max, rng.choice([None, 0.05]))
    # Yaws near +-pi make the FOV cross the disc's -x axis, where theta wraps.
    yaw = rng.choice([rng.uniform(-7, 7), math.pi - 0.01, -math.pi + 0.01, math.pi])
    sectors = int(rng.integers(1, 17))
    fp, dx, dy = disc.footprint(yaw, fov / 2, 500)
    idx, count, mass = disc.sector_groups(yaw, fov / 2, sectors, model)
    assert count.shape == mass.shape == (disc.n_rings, sectors)
    # Empty sector-rings are in the disc's table too: the groups are the others.
    group_ring = np.nonzero(count)[0]
    group_count, group_mass = count[count > 0], mass[count > 0]
    want_cell, want_ring, want_mass = ism_groups(fp, model, sectors)
    np.testing.assert_array_equal(disc.flat_cells(idx, 500), fp.cells)
    np.testing.assert_array_equal(np.repeat(np.arange(group_ring.size), group_count), want_cell)
    np.testing.assert_array_equal(group_ring, want_ring)
    np.testing.assert_allclose(group_mass, want_mass, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(group_count, np.bincount(want_cell))
    # The footprint is the sensor's FOV: every bearing within half the FOV, every range in.
    assert np.all(np.abs(fp.bearing) <= fov / 2 + 1e-12)
    r = np.hypot((dx + 0.5 - disc.offset[0]) * 0.02, (dy + 0.5 - disc.offset[1]) * 0.02)
    assert np.all((r >= model.r_min - 1e-12) & (r <= model.r_max + 1e-12))
