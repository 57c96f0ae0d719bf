"""
The mapper's map output: full maps on ``map``, the changed cells between them on ``map_updates``.

Every publication is a full ``nav_msgs/OccupancyGrid`` on ``map`` while ``full_map_period`` is 0.
With a period, a full map goes out

- at the first publication, and whenever the grid's geometry changed (a rolling window's shift,
  a growing map's growth) or it was reset: an update cannot say that;
- every ``full_map_period`` seconds if the map changed since the last one, so that a consumer
  of ``map`` alone (a costmap static layer without ``subscribe_to_updates``) follows it;
- at the first publication after a new subscriber of ``map`` appeared, if the map changed
  since the latched full map it received on joining;

and every other publication is a ``map_msgs/OccupancyGridUpdate`` on ``map_updates``: the
smallest box holding every cell whose published value changed since the publication before
(the grid derives it from the runs or tiles its publish cache converts). nav2's static layer
applies an update at once but keeps a full map for its next costmap update, so updates that
arrive between the two are lost under it; and a consumer of the updates alone never sees the
cells that changed in a full map's publication. The first update at least
:data:`CATCH_UP_DELAY` seconds after a full map therefore holds every cell changed in and since
the publication of the oldest full map that no such update followed yet (since the last reset
or change of geometry, at most).

Both topics have nav2's QoS for a map and its updates (reliable, transient local, depth 1).
"""

import time

from map_msgs.msg import OccupancyGridUpdate
from nav_msgs.msg import OccupancyGrid
from occgrid_ism.grid.cells import union_box
from occgrid_ism.ros.conversions import occupancy_grid_msg, occupancy_grid_update_msg
from occgrid_ism.ros.qos import MAP_QOS

__all__ = ['MapOutput', 'CATCH_UP_DELAY']

#: Seconds after a full map when one update re-sends every cell changed since it: longer than
#: the period of a costmap updating at 0.5 Hz or faster (nav2's global costmap: 1 Hz).
CATCH_UP_DELAY = 2.0


class MapOutput:
    """
    Publish a grid on ``topic`` and ``topic + '_updates'`` (see the module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        Creates the two publishers.
    full_map_period : float
        Seconds between full maps; 0 publishes the full map every time.
    topic : str
        The map's topic (relative names resolve in the node's namespace).
    clock : callable
        Monotonic seconds, for the periods.

    """

    def __init__(self, node, full_map_period, topic='map', clock=time.monotonic):
        self.full_map_period = float(full_map_period)
        self.map_pub = node.create_publisher(OccupancyGrid, topic, MAP_QOS)
        self.update_pub = node.create_publisher(OccupancyGridUpdate, topic + '_updates', MAP_QOS)
        self._clock = clock
        #: Publications so far: full maps and updates.
        self.full_maps = 0
        self.updates = 0
        #: Cells of the last update published.
        self.update_cells = 0
        self._full = None             # (time, generation, layout, spec) of the last full map
        self._since_full = None       # box of the cells changed since then
        self._catch_up = None         # box owed to consumers of updates (see publish)
        self._catch_up_at = None      # when it is due; None while nothing is owed
        self._subscribers = 0
        self._joined = False          # whether a subscriber of the map appeared since then

    def _poll_subscribers(self):
        count = self.map_pub.get_subscription_count()
        if count > self._subscribers:
            self._joined = True
        self._subscribers = count

    def due(self):
        """
        Whether a publication is owed though no reading changed the map since the last one.

        True when the map changed since the last full map and a full map is due (its period
        passed, or a subscriber joined), or when the catch-up update is due.
        """
        self._poll_subscribers()
        if self._full is None:
            return False
        if self._since_full is None:
            self._joined = False              # the latched full map is the current map
        elapsed = self._clock() - self._full[0]
        if self._since_full is not None and (self._joined or elapsed >= self.full_map_period):
            return True
        return self._catch_up is not None and self._clock() >= self._catch_up_at

    def publish(self, grid, stamp):
        """
        Publish ``grid`` (a LogOddsGrid or TiledLogOddsGrid) stamped ``stamp``.

        Returns ``'map'`` for a full map, ``'update'`` for an update, None when nothing was
        published (no published value changed and nothing is owed).
        """
        data = grid.published_data()
        box = grid.take_changed_box()
        spec = grid.spec
        state = (grid.generation, grid.layout, spec)
        now = self._clock()
        self._poll_subscribers()
        same_geometry = self._full is not None and self._full[1:] == state
        changed = union_box(self._since_full, box)
        if (self.full_map_period == 0.0 or not same_geometry or
                (changed is not None and
                 (self._joined or now - self._full[0] >= self.full_map_period))):
            self.map_pub.publish(occupancy_grid_msg(spec, data, stamp))
            self._full = (now,) + state
            self._since_full, self._joined = None, False
            if self.full_map_period > 0.0:
                # A consumer of the updates has the cells this map changed only from the
                # catch-up update, due CATCH_UP_DELAY after the oldest full map it has not
                # followed yet. After a reset or a change of geometry it needs this map anyway.
                if not same_geometry:
                    self._catch_up, self._catch_up_at = None, now + CATCH_UP_DELAY
                else:
                    self._catch_up = union_box(self._catch_up, box)
                    if self._catch_up_at is None:
                        self._catch_up_at = now + CATCH_UP_DELAY
            self.full_maps += 1
            return 'map'
        self._since_full = changed
        send = box
        if self._catch_up_at is not None:
            self._catch_up = union_box(self._catch_up, box)
            if now >= self._catch_up_at:
                send, self._catch_up, self._catch_up_at = self._catch_up, None, None
        if send is None:
            return None
        self.update_pub.publish(occupancy_grid_update_msg(spec, data, send, stamp))
        self.updates += 1
        self.update_cells = (send[2] - send[0]) * (send[3] - send[1])
        return 'update'
