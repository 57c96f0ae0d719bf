"""Saved map pairs: what nav2's map_server loads from them, atomicity, directories."""

import errno
import os

from nav2_rules import map_server_load as _map_server_load
import numpy as np
from occgrid_ism.grid import map_files as map_io
from occgrid_ism.grid.cells import GridSpec, logit
from occgrid_ism.grid.dense import LogOddsGrid
import pytest


def _trinary_classes(published, occupied_thresh, free_thresh):
    """Classes of published cells at the YAML's thresholds: 100, 0, or -1 (unknown, between)."""
    return np.where(published < 0, -1,
                    np.where(published > 100 * occupied_thresh, 100,
                             np.where(published < 100 * free_thresh, 0, -1)))


def _grid(seed=0, spec=None):
    """Make a grid with free, occupied, in-between, unobserved and observed-unknown cells."""
    spec = spec or GridSpec(0.05, 41, 29, -1.0, 0.5)
    grid = LogOddsGrid(spec)
    rng = np.random.default_rng(seed)
    values = rng.uniform(grid.log_odds_min, grid.log_odds_max, spec.size)
    # Every published value 0..100 at the thresholds' edges, and the known-cell edge.
    edges = logit(np.array([0.185, 0.19, 0.194, 0.195, 0.196, 0.197, 0.2, 0.205, 0.25, 0.26,
                            0.645, 0.65, 0.654, 0.655, 0.656, 0.66, 0.665]))
    values[:edges.size] = edges
    values[edges.size:edges.size + 4] = [0.0, 0.005, -0.005, 0.0099]
    grid.log_odds[:] = values.astype(np.float32)
    grid.observed[:] = rng.random(spec.size) < 0.8
    grid.observed[:edges.size + 4] = True
    return grid


def _save(how, path, grid):
    if how == 'grid':
        return map_io.save_grid(path, grid)
    # As ism_mapper calls it: probability and known cells.
    spec = grid.spec
    known = grid.known().reshape(spec.height, spec.width)
    return map_io.save_map(path, grid.probability(), known, spec)


@pytest.mark.parametrize('how', ['arrays', 'grid'])
def test_map_server_loads_the_published_grid_cell_by_cell(tmp_path, how):
    grid = _grid()
    spec = grid.spec
    _, yaml_path = _save(how, str(tmp_path / 'map'), grid)
    meta, loaded = _map_server_load(yaml_path)
    published = grid.occupancy_data().reshape(spec.height, spec.width)
    expected = _trinary_classes(published, meta['occupied_thresh'], meta['free_thresh'])
    # The map holds every kind of cell, so that no threshold choice passes by emptiness.
    assert (published == -1).sum() > 100
    assert (expected == 100).sum() > 50 and (expected == 0).sum() > 50
    between = (published >= 0) & (expected == -1)
    assert between.sum() > 50
    np.testing.assert_array_equal(loaded, expected)
    assert np.all(loaded[published == -1] == -1), 'an unknown cell loads as known'
    assert meta['resolution'] == spec.resolution
    assert meta['origin'] == [spec.origin_x, spec.origin_y, 0.0]


def test_the_two_save_paths_write_the_same_files(tmp_path):
    grid = _grid(3, GridSpec(0.02, 700, 450))
    a = _save('arrays', str(tmp_path / 'a' / 'map'), grid)
    b = _save('grid', str(tmp_path / 'b' / 'map'), grid)
    for pa, pb in zip(a, b):
        with open(pa, 'rb') as fa, open(pb, 'rb') as fb:
            assert fa.read() == fb.read()


@pytest.mark.parametrize('kwargs, name', [({'free_thresh': 0.25}, 'free_thresh'),
                                          ({'free_thresh': 0.0}, 'free_thresh'),
                                          ({'occupied_thresh': 0.15}, 'occupied_thresh'),
                                          ({'occupied_thresh': 1.0}, 'occupied_thresh')])
def test_thresholds_map_server_would_misread_are_refused(tmp_path, kwargs, name):
    with pytest.raises(ValueError, match=name):
        map_io.save_grid(str(tmp_path / 'map'), _grid(), **kwargs)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize('umask', [0o022, 0o027, 0o002], ids=['022', '027', '002'])
def test_saved_files_get_the_mode_open_would_give_them(tmp_path, umask):
    """Readable by map_server run as another user: the mode open() gives, not mkstemp's 0600."""
    old = os.umask(umask)
    try:
        with open(tmp_path / 'reference', 'wb'):
            pass
        paths = _save('grid', str(tmp_path / 'map'), _grid())
    finally:
        os.umask(old)
    want = os.stat(tmp_path / 'reference').st_mode & 0o7777
    assert want == 0o666 & ~umask
    for path in paths:
        assert os.stat(path).st_mode & 0o7777 == want, path
    # A file saved again keeps the mode it was given, as open() on an existing file does.
    os.chmod(paths[0], 0o640)
    _save('grid', str(tmp_path / 'map'), _grid(3, GridSpec(0.05, 30, 20)))
    assert os.stat(paths[0]).st_mode & 0o7777 == 0o640


def test_save_creates_missing_directories(tmp_path):
    path = str(tmp_path / 'not' / 'yet' / 'there' / 'map')
    grid = _grid()
    _, yaml_path = _save('arrays', path, grid)
    meta, loaded = _map_server_load(yaml_path)
    assert loaded.shape == (grid.spec.height, grid.spec.width)
    assert sorted(os.listdir(os.path.dirname(path))) == ['map.pgm', 'map.yaml']


def _contents(directory):
    out = {}
    for name in sorted(os.listdir(directory)):
        with open(os.path.join(directory, name), 'rb') as f:
            out[name] = f.read()
    return out


def _old_pair_and_new_grid(tmp_path):
    """Save a pair from one map; return it and another map (other size and resolution)."""
    path = str(tmp_path / 'map')
    _save('arrays', path, _grid(1, GridSpec(0.05, 30, 20)))
    return path, _contents(tmp_path), _grid(2, GridSpec(0.1, 25, 35, 1.0, 2.0))


@pytest.mark.parametrize('how', ['arrays', 'grid'])
def test_failed_yaml_write_leaves_the_old_pair_and_no_temporary(tmp_path, monkeypatch, how):
    path, old, grid = _old_pair_and_new_grid(tmp_path)
    real_fsync = os.fsync

    def failing_fsync(fd):
        # The disk fills up while the YAML is written (whatever the writer calls its file).
        if '.yaml' in os.readlink(f'/proc/self/fd/{fd}'):
            raise OSError(errno.ENOSPC, 'No space left on device')
        real_fsync(fd)

    monkeypatch.setattr(os, 'fsync', failing_fsync)
    with pytest.raises(OSError, match='No space'):
        _save(how, path, grid)
    assert _contents(tmp_path) == old


def test_failed_pgm_write_leaves_the_old_pair_and_no_temporary(tmp_path, monkeypatch):
    path, old, grid = _old_pair_and_new_grid(tmp_path)

    def failing_conversion(cells=None):
        raise MemoryError('while converting the image')

    monkeypatch.setattr(grid, 'occupancy_data', failing_conversion)
    with pytest.raises(MemoryError):
        map_io.save_grid(path, grid)
    assert _contents(tmp_path) == old


def test_failed_yaml_rename_leaves_the_new_pgm_beside_the_old_yaml(tmp_path, monkeypatch):
    """The one documented mixed state: the YAML's rename fails after the PGM's."""
    path, old, grid = _old_pair_and_new_grid(tmp_path)
    real_replace = os.replace

    def failing_replace(src, dst):
        if str(dst).endswith('.yaml'):
            raise OSError(errno.EACCES, 'Permission denied')
        real_replace(src, dst)

    monkeypatch.setattr(os, 'replace', failing_replace)
    with pytest.raises(OSError):
        map_io.save_grid(path, grid)
    now = _contents(tmp_path)
    assert sorted(now) == ['map.pgm', 'map.yaml']
    assert now['map.yaml'] == old['map.yaml']
    monkeypatch.setattr(os, 'replace', real_replace)
    map_io.save_grid(str(tmp_path / 'fresh'), grid)
    with open(tmp_path / 'fresh.pgm', 'rb') as f:
        assert now['map.pgm'] == f.read()


def test_saving_one_map_again_only_renames_its_pgm(tmp_path, monkeypatch):
    path = str(tmp_path / 'map')
    grid = _grid(4)
    map_io.save_grid(path, grid)
    renamed = []
    real_replace = os.replace
    monkeypatch.setattr(os, 'replace', lambda src, dst: (renamed.append(os.path.basename(dst)),
                                                         real_replace(src, dst)))
    grid.log_odds[:] = -grid.log_odds
    map_io.save_grid(path, grid)
    assert renamed == ['map.pgm']
    meta, loaded = _map_server_load(path + '.yaml')
    published = grid.occupancy_data().reshape(grid.spec.height, grid.spec.width)
    np.testing.assert_array_equal(
        loaded, _trinary_classes(published, meta['occupied_thresh'], meta['free_thresh']))
    assert sorted(os.listdir(tmp_path)) == ['map.pgm', 'map.yaml']


def test_load_map_reads_back_the_image_bottom_up(tmp_path):
    grid = _grid(5)
    map_io.save_grid(str(tmp_path / 'map'), grid)
    meta, image = map_io.load_map(str(tmp_path / 'map.yaml'))
    published = grid.occupancy_data().reshape(grid.spec.height, grid.spec.width)
    np.testing.assert_array_equal(image, map_io.trinary_image(published))
    assert meta['image'] == 'map.pgm'
