"""
A transform buffer of the package's own, for a node where ``tf2_ros`` is not importable.

It keeps what ``/tf`` and ``/tf_static`` say about a tree of coordinate frames and answers "the
pose of frame ``source`` in frame ``target`` at time ``t``", as ``tf2_ros.Buffer`` does:

- every frame has one parent, that of its newest transform; an edge parent -> child holds the
  pose of the child in the parent (a frame that two publishers give two parents in turn keeps
  a history per parent);
- a dynamic edge keeps ``cache_time`` seconds of samples, sorted by stamp; a lookup between two
  samples interpolates the translation linearly and the rotation by slerp;
- a static edge (``/tf_static``) has one timeless sample;
- a lookup chains the edges up from both frames to their common ancestor;
- a stamp outside any dynamic edge's samples is refused: the buffer never extrapolates, the
  caller waits for the transform to arrive (or gives up after its tolerance);
- a sample more than ``jump_back`` seconds older than the newest of its edge (a bag played in a
  loop, a simulator reset) clears every dynamic edge's history, as ``tf2_ros`` does when the
  clock jumps back; :meth:`TransformBuffer.set_transform` returns True then, for the node to log.

No ROS here: stamps are integer nanoseconds, poses are tuples; message conversion belongs to the
nodes. Quaternions are ``(x, y, z, w)`` as in ``geometry_msgs/Quaternion``.
"""

from bisect import bisect_left
from collections import namedtuple
import math

__all__ = ['normalize_quaternion', 'Transform', 'TransformError', 'TransformBuffer']

_NS = 1_000_000_000


def normalize_quaternion(x, y, z, w):
    """
    Return the unit quaternion of ``(x, y, z, w)``.

    Parameters
    ----------
    x, y, z, w : float
        Components, ``w`` the scalar part (the order of ``geometry_msgs/Quaternion``).

    Returns
    -------
    tuple of float
        ``(x, y, z, w)`` divided by its norm.

    Raises
    ------
    ValueError
        If a component is not finite or the norm is zero (below 1e-12).

    Examples
    --------
    >>> normalize_quaternion(0.0, 0.0, 0.0, 2.0)
    (0.0, 0.0, 0.0, 1.0)

    """
    try:
        x, y, z, w = float(x), float(y), float(z), float(w)
    except (TypeError, ValueError):
        raise ValueError(f'quaternion must be four numbers, got {(x, y, z, w)!r}') from None
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm):
        raise ValueError(f'quaternion must be finite, got {(x, y, z, w)!r}')
    if norm < 1e-12:
        raise ValueError(f'quaternion must have a non-zero norm, got {(x, y, z, w)!r}')
    return (x / norm, y / norm, z / norm, w / norm)


def _qmul(a, b):
    """Hamilton product ``a * b`` of two ``(x, y, z, w)`` quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def _rotate(q, v):
    """Rotate the vector ``v`` by the unit quaternion ``q``: ``v + 2w(u x v) + 2u x (u x v)``."""
    qx, qy, qz, qw = q
    vx, vy, vz = v
    cx = 2.0 * (qy * vz - qz * vy)
    cy = 2.0 * (qz * vx - qx * vz)
    cz = 2.0 * (qx * vy - qy * vx)
    return (vx + qw * cx + qy * cz - qz * cy,
            vy + qw * cy + qz * cx - qx * cz,
            vz + qw * cz + qx * cy - qy * cx)


def _slerp(a, b, s):
    """
    Spherical linear interpolation from unit quaternion ``a`` (s = 0) to ``b`` (s = 1).

    Takes the shorter arc (``b`` and ``-b`` are the same rotation); nearly equal rotations are
    interpolated linearly and renormalised, where slerp's ``sin`` would divide by almost zero.
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    dot = ax * bx + ay * by + az * bz + aw * bw
    if dot < 0.0:
        bx, by, bz, bw, dot = -bx, -by, -bz, -bw, -dot
    if dot > 0.9995:
        ka, kb = 1.0 - s, s
    else:
        theta = math.acos(dot)
        sin_theta = math.sin(theta)
        ka = math.sin((1.0 - s) * theta) / sin_theta
        kb = math.sin(s * theta) / sin_theta
    x, y, z, w = ka * ax + kb * bx, ka * ay + kb * by, ka * az + kb * bz, ka * aw + kb * bw
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / norm, y / norm, z / norm, w / norm)


class Transform(namedtuple('Transform', ('translation', 'rotation'))):
    """
    A rigid transform: the pose of a child (source) frame in its parent (target) frame.

    Attributes
    ----------
    translation : tuple of float
        ``(x, y, z)``, the child's origin in the parent frame.
    rotation : tuple of float
        ``(x, y, z, w)``, unit quaternion rotating child axes into parent axes.

    The plain constructor trusts its arguments (the buffer builds many); :meth:`create`
    validates and normalises.

    """

    __slots__ = ()

    @classmethod
    def create(cls, translation=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0, 1.0)):
        """
        Build a transform from any three numbers and any non-zero quaternion.

        Parameters
        ----------
        translation : sequence of 3 float
            Finite ``(x, y, z)``.
        rotation : sequence of 4 float
            ``(x, y, z, w)``, normalised here.

        Returns
        -------
        Transform

        Raises
        ------
        ValueError
            For a translation that is not three finite numbers, or a bad quaternion (see
            :func:`normalize_quaternion`).

        """
        try:
            tx, ty, tz = (float(v) for v in translation)
        except (TypeError, ValueError):
            raise ValueError(
                f'translation must be three numbers, got {translation!r}') from None
        if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz)):
            raise ValueError(f'translation must be finite, got {translation!r}')
        try:
            qx, qy, qz, qw = rotation
        except (TypeError, ValueError):
            raise ValueError(f'rotation must be four numbers, got {rotation!r}') from None
        return cls((tx, ty, tz), normalize_quaternion(qx, qy, qz, qw))

    @classmethod
    def identity(cls):
        """Return the identity transform."""
        return cls((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))

    def compose(self, other):
        """
        Chain two transforms: ``self`` (B in A) composed with ``other`` (C in B) is C in A.

        Parameters
        ----------
        other : Transform
            Pose of a frame C in this transform's child frame B.

        Returns
        -------
        Transform
            Pose of C in this transform's parent frame A.

        """
        tx, ty, tz = _rotate(self.rotation, other.translation)
        sx, sy, sz = self.translation
        return Transform((sx + tx, sy + ty, sz + tz), _qmul(self.rotation, other.rotation))

    def inverse(self):
        """
        Return the inverse transform: the parent's pose in the child frame.

        Returns
        -------
        Transform

        """
        qx, qy, qz, qw = self.rotation
        conj = (-qx, -qy, -qz, qw)
        tx, ty, tz = _rotate(conj, self.translation)
        return Transform((-tx, -ty, -tz), conj)

    def apply(self, point):
        """
        Map a point given in the child frame into the parent frame.

        Parameters
        ----------
        point : sequence of 3 float
            Coordinates in the child frame.

        Returns
        -------
        tuple of float

        """
        rx, ry, rz = _rotate(self.rotation, point)
        tx, ty, tz = self.translation
        return (tx + rx, ty + ry, tz + rz)

    def planar(self):
        """
        Project the pose onto the parent's xy plane.

        Returns
        -------
        x, y : float
            The translation's x and y (z is dropped).
        yaw : float
            Heading of the child's x axis projected onto the parent's xy plane,
            ``atan2(R[1, 0], R[0, 0])`` of the full rotation matrix R, in (-pi, pi]. Unlike
            ``2 atan2(q.z, q.w)`` this stays right for a rolled or pitched frame. It is 0 when
            the child's x axis is vertical (no heading exists).
        tilt : float
            Angle in radians, in [0, pi], between the child's z axis and the parent's z axis:
            how far roll and pitch, which the projection discards, took the frame from level.

        """
        x, y, z, w = self.rotation
        r00 = 1.0 - 2.0 * (y * y + z * z)
        r10 = 2.0 * (x * y + z * w)
        r02 = 2.0 * (x * z + y * w)
        r12 = 2.0 * (y * z - x * w)
        r22 = 1.0 - 2.0 * (x * x + y * y)
        yaw = math.atan2(r10, r00)
        tilt = math.atan2(math.hypot(r02, r12), r22)
        return self.translation[0], self.translation[1], yaw, tilt


class TransformError(LookupError):
    """
    A lookup that the buffer cannot answer.

    Attributes
    ----------
    reason : str
        ``'unknown_frame'`` (a frame no transform has named), ``'no_path'`` (the two frames
        are in separate trees) or ``'extrapolation'`` (the stamp lies outside the samples of
        a dynamic edge of the chain).
    target, source : str
        The frames of the lookup.
    stamp_ns : int
        The stamp of the lookup (0: latest common time).
    future : bool or None
        For ``'extrapolation'``: True when the stamp is newer than an edge's newest sample (or
        the edge has none), so waiting may help; False when it is older than the oldest kept
        sample, which never comes back. None for the other reasons.

    """

    UNKNOWN_FRAME = 'unknown_frame'
    NO_PATH = 'no_path'
    EXTRAPOLATION = 'extrapolation'

    def __init__(self, reason, message, target, source, stamp_ns, future=None):
        super().__init__(message)
        self.reason = reason
        self.target = target
        self.source = source
        self.stamp_ns = stamp_ns
        self.future = future


def _seconds(stamp_ns):
    """Format integer nanoseconds as seconds for messages."""
    return f'{stamp_ns // _NS}.{stamp_ns % _NS:09d} s'


def _frame_id(frame, name):
    """Normalise a frame id as tf2 does (one leading '/' dropped); ValueError if empty."""
    if not isinstance(frame, str):
        raise ValueError(f'{name} must be a string, got {frame!r}')
    if frame.startswith('/'):
        frame = frame[1:]
    if not frame:
        raise ValueError(f'{name} must be a non-empty frame id, got {frame!r}')
    return frame


def _stamp(stamp_ns, name):
    """Check an integer nanosecond stamp (numpy integers welcome); ValueError otherwise."""
    if isinstance(stamp_ns, bool):
        raise ValueError(f'{name} must be integer nanoseconds, got {stamp_ns!r}')
    try:
        stamp = stamp_ns.__index__()
    except AttributeError:
        raise ValueError(f'{name} must be integer nanoseconds, got {stamp_ns!r}') from None
    if stamp < 0:
        raise ValueError(f'{name} must be >= 0, got {stamp_ns!r}')
    return stamp


class _Edge:
    """The samples of one parent -> child edge (one timeless sample if static)."""

    __slots__ = ('parent', 'static', 'stamps', 'values')

    def __init__(self, parent, static):
        self.parent = parent
        self.static = static
        self.stamps = []
        self.values = []


class TransformBuffer:
    """
    Transforms between the frames of a tree, kept over time, looked up at a stamp.

    Parameters
    ----------
    cache_time : float
        Seconds of history kept per dynamic edge, counted back from its newest sample
        (tf2_ros's default is 10 s).
    jump_back : float
        A dynamic sample older than its edge's newest by more than this many seconds is taken
        for a time jump backwards: the dynamic history of every edge is cleared first.

    Notes
    -----
    The newest :meth:`set_transform` of a child decides its parent and whether it is static,
    as tf2 keeps the latest parent. The samples of the parent left are set aside, and come
    back if that parent does: two publishers that give one frame two parents in turn each
    keep their history, so lookups still interpolate (counted in :attr:`parent_switches`,
    the parents named in :attr:`rival_parents`). Lookups never extrapolate: a stamp
    after an edge's newest sample raises :class:`TransformError` with ``future=True``, and a
    node holds the reading until the transform arrives or its tolerance passes.

    """

    def __init__(self, cache_time=10.0, jump_back=1.0):
        try:
            cache_time, jump_back = float(cache_time), float(jump_back)
        except (TypeError, ValueError):
            raise ValueError(
                f'cache_time and jump_back must be numbers, got {cache_time!r}, '
                f'{jump_back!r}') from None
        if not (math.isfinite(cache_time) and cache_time > 0.0):
            raise ValueError(f'cache_time must be finite and > 0, got {cache_time!r}')
        if not (math.isfinite(jump_back) and jump_back > 0.0):
            raise ValueError(f'jump_back must be finite and > 0, got {jump_back!r}')
        self.cache_time = cache_time
        self.jump_back = jump_back
        self._cache_ns = int(round(cache_time * _NS))
        self._jump_ns = int(round(jump_back * _NS))
        self._edges = {}        # child -> _Edge
        self._chains = {}       # (target, source) -> (source_up, target_up)
        self._aside = {}        # child -> {(parent, static): _Edge} of its former parents
        #: Number of time jumps backwards that cleared the dynamic history.
        self.time_jumps = 0
        #: Switches of a child back to a parent whose samples are still kept (two publishers).
        self.parent_switches = 0
        #: ``{child: (parent, parent)}``: the last two parents of each child that switched.
        self.rival_parents = {}

    # -- input ------------------------------------------------------------------------------

    def set_transform(self, parent, child, stamp_ns, translation, rotation, static=False):
        """
        Add the pose of ``child`` in ``parent`` at ``stamp_ns``.

        Parameters
        ----------
        parent, child : str
            Frame ids (one leading '/' is dropped, as tf2 does).
        stamp_ns : int
            Stamp in nanoseconds (ignored for a static edge, which is timeless).
        translation : sequence of 3 float
            Child origin in the parent frame.
        rotation : sequence of 4 float
            ``(x, y, z, w)`` quaternion, normalised here.
        static : bool
            True for a ``/tf_static`` transform.

        Returns
        -------
        bool
            True when this sample was a time jump backwards and cleared the dynamic history
            of every edge (before being stored); False otherwise.

        Raises
        ------
        ValueError
            For an empty or equal pair of frame ids, a negative or non-integer stamp, a
            non-finite translation, a zero or non-finite quaternion, or an edge that would close
            a loop in the tree.

        """
        parent = _frame_id(parent, 'parent')
        child = _frame_id(child, 'child')
        if parent == child:
            raise ValueError(f'parent and child must differ, got {parent!r} twice')
        stamp = _stamp(stamp_ns, 'stamp_ns')
        transform = Transform.create(translation, rotation)
        value = transform.translation + transform.rotation
        static = bool(static)

        edge = self._edges.get(child)
        if edge is None or edge.parent != parent or edge.static != static:
            frame = parent
            while frame is not None:
                if frame == child:
                    raise ValueError(
                        f'transform {parent!r} -> {child!r} would close a loop: {child!r} is '
                        f'an ancestor of {parent!r}')
                above = self._edges.get(frame)
                frame = None if above is None else above.parent
            edge = self._switch_parent(child, edge, parent, static, stamp)
        if static:
            edge.values = [value]
            return False

        jumped = False
        if edge.stamps and stamp < edge.stamps[-1] - self._jump_ns:
            self._clear_dynamic()
            self.time_jumps += 1
            jumped = True
        stamps, values = edge.stamps, edge.values
        if not stamps or stamp > stamps[-1]:
            stamps.append(stamp)
            values.append(value)
        else:
            k = bisect_left(stamps, stamp)
            if stamps[k] == stamp:
                values[k] = value
            elif stamp < stamps[-1] - self._cache_ns:
                return jumped            # older than the history kept: tf2 drops it too
            else:
                stamps.insert(k, stamp)
                values.insert(k, value)
        cut = bisect_left(stamps, stamps[-1] - self._cache_ns)
        if cut:
            del stamps[:cut]
            del values[:cut]
        return jumped

    def _switch_parent(self, child, edge, parent, static, stamp):
        """
        Make ``parent`` the parent of ``child``; return its edge.

        The edge left keeps its samples aside, and the one taken back is the one set aside for
        that parent (if any): two publishers that give a frame two parents in turn each keep
        their own history, and a lookup uses the parent of the newest transform. Switching back
        to a parent whose samples still lie within ``cache_time`` (a rival, not a re-parenting)
        is counted in :attr:`parent_switches`, the pair kept in :attr:`rival_parents`.
        """
        aside = self._aside.setdefault(child, {})
        if edge is not None:
            aside[(edge.parent, edge.static)] = edge
        taken = aside.pop((parent, static), None)
        # Edges set aside whose history is over are forgotten.
        for key in [k for k, e in aside.items()
                    if not e.static and (not e.stamps or e.stamps[-1] < stamp - self._cache_ns)]:
            del aside[key]
        if not aside:
            del self._aside[child]
        if taken is not None and (taken.static or (
                taken.stamps and taken.stamps[-1] >= stamp - self._cache_ns)):
            self.parent_switches += 1
            if edge is not None:
                self.rival_parents[child] = (edge.parent, parent)
        else:
            taken = _Edge(parent, static)
        self._edges[child] = taken
        self._chains.clear()
        return taken

    def clear(self, static=False):
        """
        Forget the dynamic history of every edge (the frames stay known).

        Parameters
        ----------
        static : bool
            Also forget every edge, static ones included (an empty buffer). By default
            static transforms stay, as with tf2_ros, since ``/tf_static`` is not sent again.

        """
        if static:
            self._edges.clear()
            self._aside.clear()
            self._chains.clear()
        else:
            self._clear_dynamic()

    def _clear_dynamic(self):
        for edge in self._edges.values():
            if not edge.static:
                edge.stamps = []
                edge.values = []
        for aside in self._aside.values():
            for edge in aside.values():
                if not edge.static:
                    edge.stamps = []
                    edge.values = []

    # -- queries ----------------------------------------------------------------------------

    def frames(self):
        """
        Return every known frame with its parent, for diagnostics.

        Returns
        -------
        dict
            ``{frame: (parent, kind, oldest_ns, newest_ns)}`` sorted by frame id; roots have
            parent None and kind ``'root'``; ``kind`` is ``'static'`` or ``'dynamic'``;
            ``oldest_ns``/``newest_ns`` are the stamps of a dynamic edge's samples (None if it
            has none, or for static edges and roots).

        """
        out = {}
        for child, edge in self._edges.items():
            if edge.static or not edge.stamps:
                span = (None, None)
            else:
                span = (edge.stamps[0], edge.stamps[-1])
            out[child] = (edge.parent, 'static' if edge.static else 'dynamic') + span
            if edge.parent not in self._edges:
                out[edge.parent] = (None, 'root', None, None)
        return dict(sorted(out.items()))

    def _known(self, frame):
        if frame in self._edges:
            return True
        return any(edge.parent == frame for edge in self._edges.values())

    def _chain(self, target, source, stamp):
        """
        Edges from ``source`` and from ``target`` up to their common ancestor.

        ``stamp`` (the lookup's, or None) only goes into the error messages.

        Returns
        -------
        tuple
            ``(source_up, target_up)``: tuples of child frame ids whose edges lead from each
            frame up to the ancestor, nearest first. Cached until the tree changes.

        """
        key = (target, source)
        chain = self._chains.get(key)
        if chain is not None:
            return chain
        at = '' if stamp is None else f' at {_seconds(stamp)}'
        for frame in (target, source):
            if not self._known(frame):
                raise TransformError(
                    TransformError.UNKNOWN_FRAME,
                    f'frame {frame!r} is unknown: no transform names it (lookup of {source!r} '
                    f'in {target!r}{at})', target, source, stamp)
        up = [source]
        while up[-1] in self._edges:
            up.append(self._edges[up[-1]].parent)
        position = {frame: i for i, frame in enumerate(up)}
        down = [target]
        while down[-1] not in position and down[-1] in self._edges:
            down.append(self._edges[down[-1]].parent)
        if down[-1] not in position:
            raise TransformError(
                TransformError.NO_PATH,
                f'no path from {source!r} (tree of {up[-1]!r}) to {target!r} (tree of '
                f'{down[-1]!r}){at}', target, source, stamp)
        chain = (tuple(up[:position[down[-1]]]), tuple(down[:-1]))
        self._chains[key] = chain
        return chain

    def _latest(self, children):
        """Newest stamp common to the dynamic edges of ``children`` (None: all static)."""
        latest = None
        for child in children:
            edge = self._edges[child]
            if edge.static:
                continue
            newest = edge.stamps[-1] if edge.stamps else -1
            if latest is None or newest < latest:
                latest = newest
        return latest

    def latest_common_stamp(self, target, source):
        """
        Return the newest stamp at which ``source`` can be looked up in ``target``.

        Parameters
        ----------
        target, source : str
            Frame ids.

        Returns
        -------
        int or None
            The oldest of the newest samples of the chain's dynamic edges (what a lookup at
            stamp 0 uses); None when the chain is static only (any stamp works), -1 when a
            dynamic edge has no sample.

        Raises
        ------
        TransformError
            For an unknown frame or frames without a path.

        """
        target = _frame_id(target, 'target')
        source = _frame_id(source, 'source')
        source_up, target_up = self._chain(target, source, None)
        return self._latest(source_up + target_up)

    def _sample(self, child, stamp, target, source, asked):
        """Return the pose of ``child`` in its parent at ``stamp`` (7-tuple) or raise."""
        edge = self._edges[child]
        values = edge.values
        if edge.static:
            return values[0]
        stamps = edge.stamps
        if not stamps or stamp < stamps[0] or stamp > stamps[-1]:
            future = not stamps or stamp > stamps[-1]
            if stamps:
                held = f'it holds {_seconds(stamps[0])} to {_seconds(stamps[-1])}'
            else:
                held = 'it holds no sample'
            raise TransformError(
                TransformError.EXTRAPOLATION,
                f'lookup of {source!r} in {target!r} at {_seconds(stamp)} would extrapolate '
                f'{"forward" if future else "backward"} on {edge.parent!r} -> {child!r}: {held}',
                target, source, asked, future)
        k = bisect_left(stamps, stamp)
        if stamps[k] == stamp:
            return values[k]
        t0, t1 = stamps[k - 1], stamps[k]
        a, b = values[k - 1], values[k]
        s = (stamp - t0) / (t1 - t0)
        q = _slerp(a[3:], b[3:], s)
        return (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2]),
                q[0], q[1], q[2], q[3])

    def lookup(self, target, source, stamp_ns=0):
        """
        Return the pose of frame ``source`` in frame ``target`` at ``stamp_ns``.

        Parameters
        ----------
        target, source : str
            Frame ids (one leading '/' is dropped).
        stamp_ns : int
            Stamp in nanoseconds; 0 means the latest time common to the chain's dynamic edges,
            as in tf2.

        Returns
        -------
        Transform
            Source's origin and axes in the target frame.

        Raises
        ------
        TransformError
            ``reason`` 'unknown_frame', 'no_path', or 'extrapolation' for a stamp outside the
            samples of a dynamic edge of the chain (never extrapolated: wait and retry).
        ValueError
            For an empty frame id or a negative or non-integer stamp.

        """
        target = _frame_id(target, 'target')
        source = _frame_id(source, 'source')
        asked = _stamp(stamp_ns, 'stamp_ns')
        source_up, target_up = self._chain(target, source, asked)
        stamp = asked
        if stamp == 0:
            stamp = self._latest(source_up + target_up)
            if stamp is not None and stamp < 0:
                stamp = 0
        # Pose of source in the ancestor: edges composed from the ancestor down.
        src = None
        for child in reversed(source_up):
            value = self._sample(child, stamp, target, source, asked)
            src = value if src is None else _compose7(src, value)
        tgt = None
        for child in reversed(target_up):
            value = self._sample(child, stamp, target, source, asked)
            tgt = value if tgt is None else _compose7(tgt, value)
        if tgt is not None:
            tgt = _inverse7(tgt)
            src = tgt if src is None else _compose7(tgt, src)
        if src is None:
            return Transform.identity()
        return Transform(src[:3], src[3:])

    def can_transform(self, target, source, stamp_ns=0):
        """
        Tell whether :meth:`lookup` would succeed.

        Parameters
        ----------
        target, source : str
            Frame ids.
        stamp_ns : int
            As for :meth:`lookup`.

        Returns
        -------
        bool

        """
        try:
            self.lookup(target, source, stamp_ns)
        except TransformError:
            return False
        return True


def _compose7(a, b):
    """Compose two ``(tx, ty, tz, qx, qy, qz, qw)`` tuples: ``b`` given in ``a``'s child."""
    qa = a[3:]
    rx, ry, rz = _rotate(qa, b[:3])
    return (a[0] + rx, a[1] + ry, a[2] + rz) + _qmul(qa, b[3:])


def _inverse7(a):
    """Invert a ``(tx, ty, tz, qx, qy, qz, qw)`` tuple."""
    conj = (-a[3], -a[4], -a[5], a[6])
    tx, ty, tz = _rotate(conj, a[:3])
    return (-tx, -ty, -tz) + conj
