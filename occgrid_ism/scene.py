"""
Scenes: targets as boxes, circles, segments, polylines and polygons; exact ray casting.

A scene file (YAML) reads::

    name: demo
    bounds: [xmin, ymin, xmax, ymax]
    targets:
      - {type: box, center: [x, y], size: [sx, sy], yaw: 0.0}
      - {type: circle, center: [x, y], radius: r}
      - {type: segment, points: [[x0, y0], [x1, y1]]}
      - {type: polyline, points: [[x0, y0], [x1, y1], [x2, y2]]}
      - {type: polygon, points: [[x0, y0], [x1, y1], [x2, y2]]}
"""

import math

import numpy as np

__all__ = ['Scene', 'SceneError', 'load_scene']


class SceneError(ValueError):
    """A scene file or description that cannot be used; the message names file and field."""


def _points(value, where, minimum):
    try:
        pts = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f'{where}: points must be a list of [x, y] pairs') from None
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < minimum or not np.all(np.isfinite(pts)):
        raise SceneError(f'{where}: points must be at least {minimum} finite [x, y] pairs')
    return pts


def _pair(target, key, where, positive=False):
    value = target.get(key)
    try:
        pair = [float(v) for v in value]
    except (TypeError, ValueError):
        raise SceneError(f'{where}.{key}: must be two numbers, got {value!r}') from None
    if len(pair) != 2 or not all(math.isfinite(v) for v in pair) or \
            (positive and min(pair) <= 0):
        raise SceneError(f'{where}.{key}: must be two finite{" positive" if positive else ""} '
                         f'numbers, got {value!r}')
    return pair


class Scene:
    """
    Targets of a 2D world: line segments (outlines) and circles, plus filled regions.

    Parameters
    ----------
    description : dict
        The parsed YAML (see the module docstring).
    source : str
        Where it came from, for error messages.

    """

    def __init__(self, description, source='<scene>'):
        if not isinstance(description, dict):
            raise SceneError(f'{source}: a scene is a mapping with bounds and targets')
        self.name = str(description.get('name', source))
        try:
            bounds = [float(v) for v in description.get('bounds', ())]
        except (TypeError, ValueError):
            bounds = []
        if len(bounds) != 4 or not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
            raise SceneError(f'{source}: bounds must be [xmin, ymin, xmax, ymax] with min < max')
        self.bounds = tuple(bounds)
        targets = description.get('targets')
        if not isinstance(targets, list) or not targets:
            raise SceneError(f'{source}: targets must be a non-empty list')
        segments, circles, polygons = [], [], []
        for i, target in enumerate(targets):
            where = f'{source}: targets[{i}]'
            if not isinstance(target, dict):
                raise SceneError(f'{where}: must be a mapping with a type')
            kind = target.get('type')
            if kind == 'box':
                cx, cy = _pair(target, 'center', where)
                sx, sy = _pair(target, 'size', where, positive=True)
                yaw = float(target.get('yaw', 0.0))
                c, s = math.cos(yaw), math.sin(yaw)
                corners = [(-sx / 2, -sy / 2), (sx / 2, -sy / 2), (sx / 2, sy / 2),
                           (-sx / 2, sy / 2)]
                poly = np.array([(cx + c * u - s * v, cy + s * u + c * v) for u, v in corners])
                polygons.append(poly)
            elif kind == 'circle':
                cx, cy = _pair(target, 'center', where)
                radius = float(target.get('radius', float('nan')))
                if not (math.isfinite(radius) and radius > 0):
                    raise SceneError(f'{where}.radius: must be a positive number')
                circles.append((cx, cy, radius))
            elif kind in ('segment', 'polyline'):
                pts = _points(target.get('points'), f'{where}.points', 2)
                if kind == 'segment' and len(pts) != 2:
                    raise SceneError(f'{where}.points: a segment has exactly two points')
                segments.extend(zip(pts[:-1], pts[1:]))
            elif kind == 'polygon':
                polygons.append(_points(target.get('points'), f'{where}.points', 3))
            else:
                raise SceneError(f'{where}.type: {kind!r} is not one of box, circle, segment, '
                                 'polyline, polygon')
        for poly in polygons:
            segments.extend(zip(poly, np.roll(poly, -1, axis=0)))
        self.segments = np.array([np.concatenate(s) for s in segments]).reshape(-1, 4)
        self.circles = np.array(circles, dtype=float).reshape(-1, 3)
        self.polygons = polygons

    def ray_distances(self, origin, angles):
        """
        Exact distance along each ray to the first target surface (``inf`` for none).

        Parameters
        ----------
        origin : tuple of float
            ``(x, y)`` of the rays' start.
        angles : array_like
            World angles of the rays, radians.

        Returns
        -------
        ndarray
            Distances, metres.

        """
        ox, oy = float(origin[0]), float(origin[1])
        angles = np.asarray(angles, dtype=float)
        dx, dy = np.cos(angles)[:, None], np.sin(angles)[:, None]
        best = np.full(angles.shape, np.inf)
        if len(self.segments):
            x0, y0, x1, y1 = (self.segments[:, k][None, :] for k in range(4))
            ex, ey = x1 - x0, y1 - y0
            denom = dx * ey - dy * ex
            with np.errstate(divide='ignore', invalid='ignore'):
                t = ((x0 - ox) * ey - (y0 - oy) * ex) / denom
                u = ((x0 - ox) * dy - (y0 - oy) * dx) / denom
            hit = (np.abs(denom) > 1e-15) & (t >= 0) & (u >= 0) & (u <= 1)
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=1))
        if len(self.circles):
            cx, cy, rad = (self.circles[:, k][None, :] for k in range(3))
            fx, fy = ox - cx, oy - cy
            b = fx * dx + fy * dy
            disc = b * b - (fx * fx + fy * fy - rad * rad)
            root = np.sqrt(np.maximum(disc, 0.0))
            t_near = -b - root
            t = np.where(t_near >= 0, t_near, -b + root)
            hit = (disc >= 0) & (t >= 0)
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=1))
        return best

    def occupancy(self, spec):
        """
        Ground truth raster for a grid: True where a cell holds target (inside or on a surface).

        Returns
        -------
        ndarray of bool, shape (height, width)

        """
        x, y = spec.cell_centers()
        occ = np.zeros(x.shape, dtype=bool)
        for poly in self.polygons:
            inside = np.zeros(x.shape, dtype=bool)
            for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
                crosses = (y0 > y) != (y1 > y)
                with np.errstate(divide='ignore', invalid='ignore'):
                    xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
                inside ^= crosses & (x < xi)
            occ |= inside
        for cx, cy, rad in self.circles:
            occ |= np.hypot(x - cx, y - cy) <= rad
        half = spec.resolution / 2.0
        for x0, y0, x1, y1 in self.segments:
            ex, ey = x1 - x0, y1 - y0
            length2 = ex * ex + ey * ey
            t = np.clip(((x - x0) * ex + (y - y0) * ey) / length2, 0.0, 1.0)
            px, py = x0 + t * ex - x, y0 + t * ey - y
            occ |= (np.abs(px) <= half) & (np.abs(py) <= half)
        return occ


def load_scene(path):
    """Read a scene YAML file; a bad file raises SceneError naming the file and the field."""
    import yaml
    try:
        with open(path) as f:
            description = yaml.safe_load(f)
    except OSError as exc:
        raise SceneError(f'{path}: cannot be read ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise SceneError(f'{path}: is not valid YAML ({exc})') from None
    return Scene(description, str(path))
