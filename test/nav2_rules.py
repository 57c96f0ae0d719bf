"""
What nav2 (Jazzy) does with a map, written here from its sources, for tests to judge maps by.

- :func:`map_server_load`: nav2_map_server ``map_io.cpp`` ``loadMapFromFile`` in trinary mode.
- :func:`interpret_value`: nav2_costmap_2d ``static_layer.cpp`` ``StaticLayer::interpretValue``,
  the cost a costmap's static layer gives an ``OccupancyGrid.data`` value.
- :class:`StaticLayerLike`: how ``StaticLayer`` takes maps and updates: the first map at once,
  later ones kept until its next costmap update (``updateBounds``), an
  ``OccupancyGridUpdate`` on ``<map topic>_updates`` written into the layer at once (if it lies
  inside the layer and is in the map's frame).

No occgrid_ism code is used.
"""

import os

import numpy as np
import yaml

#: nav2_costmap_2d/cost_values.hpp.
NO_INFORMATION, LETHAL_OBSTACLE, INSCRIBED_INFLATED_OBSTACLE, FREE_SPACE = 255, 254, 253, 0


def map_server_load(yaml_path):
    """
    Load a pair as nav2's map_server does in trinary mode: ``(meta, data)``, row 0 at the origin.

    Occupancy of a pixel ``v`` is ``1 - v / 255`` (``negate: 0``), in float32: occupied (100)
    when ``>= occupied_thresh``, free (0) when ``<= free_thresh``, else unknown (-1), as
    Jazzy's map_io.cpp does it today. Its earlier releases used ``>`` and ``<``; the two
    rules must agree on the pair (they do for the pixels 0, 205 and 254). Image row ``y`` (top
    first) becomes grid row ``height - 1 - y``.
    """
    with open(yaml_path) as f:
        meta = yaml.safe_load(f)
    assert meta['mode'] == 'trinary' and meta['negate'] == 0
    with open(os.path.join(os.path.dirname(yaml_path), meta['image']), 'rb') as f:
        raw = f.read()
    fields, pos = [], 0
    while len(fields) < 4:                      # magic, width, height, maxval
        while raw[pos:pos + 1].isspace():
            pos += 1
        end = pos
        while not raw[end:end + 1].isspace():
            end += 1
        fields.append(raw[pos:end])
        pos = end
    pos += 1                                    # one whitespace byte ends the header
    assert fields[0] == b'P5' and fields[3] == b'255'
    width, height = int(fields[1]), int(fields[2])
    pixels = np.frombuffer(raw, np.uint8, width * height, pos).reshape(height, width)
    assert len(raw) == pos + width * height
    occ = np.float32(1.0) - pixels.astype(np.float32) / np.float32(255.0)
    occupied_thresh = np.float32(meta['occupied_thresh'])
    free_thresh = np.float32(meta['free_thresh'])
    data = np.where(occ >= occupied_thresh, 100, np.where(occ <= free_thresh, 0, -1))
    older = np.where(occ > occupied_thresh, 100, np.where(occ < free_thresh, 0, -1))
    np.testing.assert_array_equal(data, older)
    return meta, data[::-1].astype(np.int8)


def _interpret(value, track_unknown_space, trinary_costmap, lethal_threshold,
               unknown_cost_value, inscribed_obstacle_cost_value):
    """StaticLayer::interpretValue of one unsigned char ``value``, branch for branch."""
    if track_unknown_space and value == unknown_cost_value:
        return NO_INFORMATION
    if not track_unknown_space and value == unknown_cost_value:
        return FREE_SPACE
    if value == inscribed_obstacle_cost_value:
        return INSCRIBED_INFLATED_OBSTACLE
    if value >= lethal_threshold:
        return LETHAL_OBSTACLE
    if trinary_costmap:
        return FREE_SPACE
    scale = value / lethal_threshold
    return int(scale * LETHAL_OBSTACLE)           # the double converted to unsigned char


def interpret_value(data, track_unknown_space=False, trinary_costmap=True,
                    lethal_threshold=100, unknown_cost_value=255,
                    inscribed_obstacle_cost_value=99):
    """
    Costs (uint8) a static layer gives ``OccupancyGrid.data`` values (int8, any shape).

    The defaults are those of nav2 Jazzy's costmap_2d_ros (``track_unknown_space`` false,
    ``trinary_costmap`` true, ``lethal_cost_threshold`` 100, ``unknown_cost_value`` 255) and
    of the static layer's ``inscribed_obstacle_cost_value`` (99). nav2 reads each int8 value as
    an unsigned char: -1 is 255.
    """
    table = np.array([_interpret(v, track_unknown_space, trinary_costmap, lethal_threshold,
                                 unknown_cost_value, inscribed_obstacle_cost_value)
                      for v in range(256)], dtype=np.uint8)
    return table[np.asarray(data, dtype=np.int8).view(np.uint8)]


class StaticLayerLike:
    """
    The map a static layer holds, from ``nav_msgs/OccupancyGrid`` and map updates.

    ``costs=False`` keeps the raw ``data`` values instead of their costs, to compare them with
    a published map cell by cell. ``buffer_maps=False`` applies every full map at once (a
    consumer without nav2's wait for the next costmap update).
    """

    def __init__(self, costs=False, buffer_maps=True, **interpret):
        self.costs = costs
        self.buffer_maps = buffer_maps
        self.interpret = interpret
        self.grid = None                 # (height, width) array, row 0 at the origin
        self.frame = None
        self.buffered = None
        self.maps = self.updates = self.ignored_updates = 0

    def _values(self, data):
        data = np.asarray(data, dtype=np.int8)
        return interpret_value(data, **self.interpret) if self.costs else data.copy()

    def _process_map(self, msg):
        width, height = msg.info.width, msg.info.height
        self.grid = self._values(msg.data).reshape(height, width)
        self.frame = msg.header.frame_id
        self.maps += 1

    def incoming_map(self, msg):
        """Take a map (the map callback): the first at once, later ones kept for update_bounds."""
        if self.grid is None or not self.buffer_maps:
            self._process_map(msg)
        else:
            self.buffered = msg

    def incoming_update(self, msg):
        """Write an update into the layer at once, unless outside it or in another frame."""
        height, width = self.grid.shape if self.grid is not None else (0, 0)
        if (msg.y < 0 or height < msg.y + msg.height or msg.x < 0 or
                width < msg.x + msg.width or msg.header.frame_id != self.frame):
            self.ignored_updates += 1
            return
        block = self._values(msg.data).reshape(msg.height, msg.width)
        self.grid[msg.y:msg.y + msg.height, msg.x:msg.x + msg.width] = block
        self.updates += 1

    def update_bounds(self):
        """Run the costmap's update: a kept map replaces the layer."""
        if self.buffered is not None:
            self._process_map(self.buffered)
            self.buffered = None
