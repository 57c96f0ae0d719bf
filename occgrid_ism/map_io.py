"""Map files in the nav2 map_server format (trinary PGM + YAML), written atomically."""

import os
import tempfile

import numpy as np

__all__ = ['save_map', 'load_map', 'atomic_write']

FREE, OCCUPIED, UNKNOWN = 254, 0, 205


def atomic_write(path, data):
    """Write ``data`` (bytes) to ``path`` through a temporary file and a rename."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix='.' + os.path.basename(path), suffix='.tmp')
    try:
        with os.fdopen(fd, 'wb') as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_map(map_path, probability, observed, spec, occupied_thresh=0.65, free_thresh=0.25):
    """
    Write ``<map_path>.pgm`` and ``<map_path>.yaml`` as nav2 map_server reads them.

    Parameters
    ----------
    map_path : str
        Path without extension.
    probability : ndarray, shape (height, width)
        Occupancy probability, row 0 at the grid origin (bottom of the image).
    observed : ndarray of bool, shape (height, width)
        Cells ever updated; the others are written unknown.
    spec : GridSpec
        Resolution and origin of the map.
    occupied_thresh, free_thresh : float
        Trinary thresholds, as in the YAML.

    Returns
    -------
    tuple of str
        The PGM and YAML paths.

    """
    image = np.full(probability.shape, UNKNOWN, dtype=np.uint8)
    image[observed & (probability >= occupied_thresh)] = OCCUPIED
    image[observed & (probability <= free_thresh)] = FREE
    image = image[::-1]                      # PGM rows run top-down, the grid's bottom-up
    height, width = image.shape
    pgm_path, yaml_path = map_path + '.pgm', map_path + '.yaml'
    atomic_write(pgm_path, b'P5\n%d %d\n255\n' % (width, height) + image.tobytes())
    text = (f'image: {os.path.basename(pgm_path)}\n'
            f'mode: trinary\n'
            f'resolution: {spec.resolution!r}\n'
            f'origin: [{spec.origin_x!r}, {spec.origin_y!r}, 0.0]\n'
            f'negate: 0\n'
            f'occupied_thresh: {occupied_thresh!r}\n'
            f'free_thresh: {free_thresh!r}\n')
    atomic_write(yaml_path, text.encode())
    return pgm_path, yaml_path


def load_map(yaml_path):
    """Read a map pair back: ``(metadata dict, image array with row 0 at the grid origin)``."""
    import yaml
    with open(yaml_path) as f:
        meta = yaml.safe_load(f)
    pgm = os.path.join(os.path.dirname(os.path.abspath(yaml_path)), meta['image'])
    with open(pgm, 'rb') as f:
        raw = f.read()
    parts = raw.split(b'\n', 3)
    if parts[0] != b'P5':
        raise ValueError(f'{pgm}: not a binary PGM (magic {parts[0]!r})')
    width, height = (int(v) for v in parts[1].split())
    image = np.frombuffer(parts[3], dtype=np.uint8, count=width * height).reshape(height, width)
    return meta, image[::-1].copy()
