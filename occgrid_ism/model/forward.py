"""
The forward sensor model over a map of occupancy beliefs: ``p(z | P(o(c)))``, eq 7 and 16.

A reading's cells are grouped by reading, then by ring (nearest first). Every cell ``c`` is
occupied with its own probability ``pi_c`` (independently), owns the chi-mass ``m_c`` of its
cross section (eq 16) and lies at its ring's distance ``r_j``. The nearest-target structure of
the SM then gives, with ``Q_j`` the probability that ring ``j`` is empty, ``E_j`` that every ring
before it is, ``D_j = sum_c pi_c m_c`` its expected PD, ``a_j = N(z; r_j, sigma(r_j))`` and ``b``
the missed-detection term of eq 7 (``N(z; z_max, sigma_hat)``, or 1 for a reported miss):

    p_SM(z) = sum_j E_j (D_j a_j + (1 - Q_j - D_j) b) + E_end b

(ISM-NOTES section 4, with a prior per cell instead of one for all). A false alarm, a detection
drawn uniformly over ``[r_min, r_max]`` with probability ``false_alarm``, is mixed in:
``p(z) = (1 - false_alarm) p_SM(z) + false_alarm U(z)``. Forcing one cell occupied replaces its
ring's ``D_j`` by ``D_j + (1 - pi_c) m_c``, empties no ring before it and hides every ring after
it, so the per-cell posteriors cost one pass too: linear in the cells, like the exact ISM.

With beliefs of 0 and 1 (a known map) this is the paper's SM itself, which is what a sensor
calibration maximises; with the beliefs of a map being built, the posteriors explain away: a
detection already explained by a likely wall gives its ring-mates little.
"""

import numpy as np

__all__ = ['ReadingCells', 'ForwardTerms', 'forward_terms', 'MAX_BELIEF']

#: Beliefs are used within ``[0, MAX_BELIEF]``: an occupied cell of a known map hides what lies
#: behind it with probability ``1 - MAX_BELIEF`` to spare, and no logarithm meets zero.
MAX_BELIEF = 1.0 - 1e-9

#: Floor of ``p(z)``: a reading no configuration explains (no false alarms allowed).
_P_FLOOR = 1e-300


class ReadingCells:
    """
    The footprint cells of a batch of readings of one sensor model, grouped by reading and ring.

    Parameters
    ----------
    cells : array_like of int
        The map cell of each entry (any index space the caller's beliefs use).
    mass : array_like of float
        The chi-mass ``m_c`` of each entry's cross section (eq 16).
    group_start : array_like of int
        Offsets of each (reading, ring) group in the entries, and the total at the end; no group
        is empty, and a reading's groups come nearest ring first.
    group_range : array_like of float
        Each group's ring distance ``r_j``, metres.
    reading_start : array_like of int
        Offsets of each reading's groups, and the number of groups at the end. A reading may have
        no group (its FOV held no cell of the map).
    z : array_like of float
        Each reading: a range, or ``+inf`` for a reported miss.

    """

    def __init__(self, cells, mass, group_start, group_range, reading_start, z):
        self.cells = np.asarray(cells, dtype=np.int64)
        self.mass = np.asarray(mass, dtype=float)
        self.group_start = np.asarray(group_start, dtype=np.int64)
        self.group_range = np.asarray(group_range, dtype=float)
        self.reading_start = np.asarray(reading_start, dtype=np.int64)
        self.z = np.asarray(z, dtype=float)
        n_groups = self.group_range.size
        if self.group_start.size != n_groups + 1 or self.group_start[-1] != self.cells.size:
            raise ValueError('group_start must hold one offset per group and the entry count')
        if n_groups and np.any(np.diff(self.group_start) <= 0):
            raise ValueError('every group must hold at least one cell')
        if self.reading_start.size != self.z.size + 1 or self.reading_start[-1] != n_groups:
            raise ValueError('reading_start must hold one offset per reading and the group count')
        if self.mass.shape != self.cells.shape:
            raise ValueError('mass must give one chi-mass per cell')
        self._index = None

    @classmethod
    def one(cls, cells, mass, ring_starts, ring_range, z):
        """
        Return the batch of one reading whose cells are grouped already (the caller checks).

        ``ring_starts`` are the offsets of its groups in ``cells``, without the total.
        """
        batch = cls.__new__(cls)
        batch.cells = cells
        batch.mass = mass
        batch.group_start = np.append(ring_starts, cells.size)
        batch.group_range = ring_range
        batch.reading_start = np.array([0, ring_range.size])
        batch.z = np.array([z], dtype=float)
        batch._index = None
        return batch

    @property
    def group_reading(self):
        """Return the reading of each group."""
        return self._indices()[0]

    @property
    def entry_group(self):
        """Return the group of each entry."""
        return self._indices()[1]

    def _indices(self):
        if self._index is None:
            self._index = (np.repeat(np.arange(self.z.size), np.diff(self.reading_start)),
                           np.repeat(np.arange(self.group_range.size),
                                     np.diff(self.group_start)))
        return self._index

    def __len__(self):
        return int(self.z.size)

    @property
    def entries(self):
        """Count the cell entries of every reading together."""
        return int(self.cells.size)

    @classmethod
    def concatenate(cls, parts):
        """Join batches (of one model) into one, readings in order."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        entries = np.cumsum([0] + [p.entries for p in parts])
        groups = np.cumsum([0] + [p.group_range.size for p in parts])
        return cls(np.concatenate([p.cells for p in parts]),
                   np.concatenate([p.mass for p in parts]),
                   np.concatenate([p.group_start[:-1] + e for p, e in zip(parts, entries)]
                                  + [entries[-1:]]),
                   np.concatenate([p.group_range for p in parts]),
                   np.concatenate([p.reading_start[:-1] + g for p, g in zip(parts, groups)]
                                  + [groups[-1:]]),
                   np.concatenate([p.z for p in parts]))

    @classmethod
    def empty(cls):
        """Return a batch of no reading."""
        return cls(np.empty(0, np.int64), np.empty(0), [0], np.empty(0), [0], np.empty(0))

    def take(self, readings):
        """Return the batch of the readings ``readings`` (a boolean mask or sorted indices)."""
        readings = np.arange(len(self))[readings]
        g0, g1 = self.reading_start[readings], self.reading_start[readings + 1]
        groups = _ranges(g0, g1)
        e0, e1 = self.group_start[groups], self.group_start[groups + 1]
        entries = _ranges(e0, e1)
        group_sizes = e1 - e0
        reading_sizes = g1 - g0
        return ReadingCells(self.cells[entries], self.mass[entries],
                            np.concatenate(([0], np.cumsum(group_sizes))),
                            self.group_range[groups],
                            np.concatenate(([0], np.cumsum(reading_sizes))), self.z[readings])


def _ranges(start, stop):
    """Concatenate ``arange(start[i], stop[i])`` for every i."""
    sizes = stop - start
    total = int(sizes.sum())
    if total == 0:
        return np.empty(0, np.int64)
    offsets = np.repeat(start - (np.cumsum(sizes) - sizes), sizes)
    return np.arange(total, dtype=np.int64) + offsets


class ForwardTerms:
    """
    What the forward model says of a batch, given the beliefs of its cells.

    Attributes
    ----------
    log_likelihood : ndarray
        ``log p(z)`` of each reading.
    posterior : ndarray
        ``P(o(c) | z)`` of each entry: its belief updated by this reading alone, the other
        cells at their beliefs.
    log_ratio : ndarray
        ``log p(z | o(c)) - log p(z | e(c))`` of each entry: how much this reading says.
    detection : ndarray
        Probability that the entry's cell produced the detection (0 for a miss).
    false_alarm : ndarray
        Probability that each reading is a false alarm.

    """

    __slots__ = ('log_likelihood', 'posterior', 'log_ratio', 'detection', 'false_alarm')

    def __init__(self, log_likelihood, posterior, log_ratio, detection, false_alarm):
        self.log_likelihood = log_likelihood
        self.posterior = posterior
        self.log_ratio = log_ratio
        self.detection = detection
        self.false_alarm = false_alarm


def _exclusive_within(values, starts):
    """Exclusive prefix sums of ``values`` restarting at every offset of ``starts``."""
    total = np.cumsum(values)
    exclusive = total - values
    counts = np.diff(starts)
    first = starts[:-1]
    base = np.zeros(counts.size)
    has = counts > 0
    base[has] = exclusive[first[has]]
    return exclusive - np.repeat(base, counts), total, base


def _reading_sums(values, starts):
    """Sum ``values`` over each reading's groups (0 for a reading of no group)."""
    if values.size == 0:
        return np.zeros(starts.size - 1)
    padded = np.concatenate((np.cumsum(values), [0.0]))
    total = np.concatenate(([0.0], padded[:-1]))
    return total[starts[1:]] - total[starts[:-1]]


def forward_terms(batch, belief, model, false_alarm=0.0, miss_blocks=1.0):
    """
    Evaluate the SM on a batch of readings given the beliefs of their cells.

    Parameters
    ----------
    batch : ReadingCells
        The readings and their cells, all of ``model``.
    belief : array_like of float
        ``P(o(c))`` of each entry of the batch (clipped to ``[0, MAX_BELIEF]``).
    model : SensorModel
        Range noise, missed-detection term, range limits (the masses are the batch's).
    false_alarm : float
        Probability, in [0, 1), that a reading is a detection drawn uniformly over
        ``[r_min, r_max]`` whatever the map holds.
    miss_blocks : float
        Probability, in [0, 1], that missed nearest targets end the reading as a missed
        detection (eq 7's second term), as the paper's SM has it (1); otherwise the sensor
        goes on to the farther rings, so that an undetected cell at the edge of the FOV does
        not hide what lies behind it (0: a ring is passed whenever its targets are missed).

    Returns
    -------
    ForwardTerms

    Examples
    --------
    One cell of chi-mass 0.9, believed occupied with 0.5, then a detection at its distance:

    >>> from occgrid_ism.model.sensor_model import SensorModel
    >>> model = SensorModel(0.3, 0.9, 0.02, 0.0, 2.0, 0.05, 0.05, 2.0)
    >>> batch = ReadingCells([0], [0.9], [0, 1], [1.0], [0, 1], [1.0])
    >>> terms = forward_terms(batch, [0.5], model)
    >>> round(float(terms.posterior[0]), 6)
    1.0
    >>> miss = ReadingCells([0], [0.9], [0, 1], [1.0], [0, 1], [float('inf')])
    >>> round(float(forward_terms(miss, [0.5], model).posterior[0]), 4)    # 0.5 * 0.1 / 0.55
    0.0909

    """
    if not 0.0 <= false_alarm < 1.0:
        raise ValueError(f'false_alarm={false_alarm!r} must lie in [0, 1)')
    if not 0.0 <= miss_blocks <= 1.0:
        raise ValueError(f'miss_blocks={miss_blocks!r} must lie in [0, 1]')
    mu = float(miss_blocks)
    pi = np.clip(np.asarray(belief, dtype=float), 0.0, MAX_BELIEF)
    m = batch.mass
    z = batch.z
    miss = ~np.isfinite(z)
    starts = batch.group_start[:-1]
    gr = batch.group_reading
    # Per reading: the missed-detection term b and the false-alarm density.
    b = np.ones(z.size)
    b[~miss] = np.exp(model.log_miss_density(z[~miss]))
    span = model.r_max - model.r_min
    inside = ~miss & (z >= model.r_min) & (z <= model.r_max)
    uniform = np.where(inside, 1.0 / span if span > 0.0 else 0.0, 0.0)
    # Per ring: Q_j (empty), D_j (expected PD), and what a reading reaching it does there:
    # detect (D_j), end as a miss (mu (1 - Q_j - D_j)), or pass on to the next ring.
    n_groups = batch.group_range.size
    if n_groups:
        log_q = np.add.reduceat(np.log1p(-pi), starts)
        d = np.add.reduceat(pi * m, starts)
    else:
        log_q, d = np.zeros(0), np.zeros(0)
    a = np.zeros(n_groups)
    finite_group = ~miss[gr]
    a[finite_group] = np.exp(model.log_detection_density(z[gr[finite_group]],
                                                         batch.group_range[finite_group]))
    blocked = mu * np.maximum(-np.expm1(log_q) - d, 0.0)
    if mu == 1.0:
        log_pass = log_q                           # exactly: a ring is passed when empty
    else:
        log_pass = np.log(np.maximum(1.0 - d - blocked, 0.0))
    log_reach, _, _ = _exclusive_within(log_pass, batch.reading_start)
    reach = np.exp(log_reach)
    bg = b[gr]
    t = reach * (d * a + blocked * bg)
    s_before, _, _ = _exclusive_within(t, batch.reading_start)
    reach_end = np.exp(_reading_sums(log_pass, batch.reading_start))
    p_sm = _reading_sums(t, batch.reading_start) + reach_end * b
    # What lies beyond each ring: p_sm minus the rings up to it.
    beyond = p_sm[gr] - s_before - t
    keep = 1.0 - false_alarm
    p = np.maximum(keep * p_sm + false_alarm * uniform, _P_FLOOR)
    # Per entry: p(z | o(c)), its ring surely occupied, the rings beyond scaled by its pass.
    g = batch.entry_group
    r = gr[g]
    d_forced = d[g] + (1.0 - pi) * m
    pass_forced = (1.0 - mu) * (1.0 - d_forced)
    pass_now = np.exp(log_pass[g])
    scale = np.divide(pass_forced, pass_now, out=np.zeros_like(pass_forced),
                      where=pass_now > 0.0)
    p_occ = keep * (s_before[g] + reach[g] * (d_forced * a[g] + mu * (1.0 - d_forced) * bg[g])
                    + scale * np.maximum(beyond[g], 0.0)) + false_alarm * uniform[r]
    p_occ = np.maximum(p_occ, _P_FLOOR)
    posterior = np.minimum(pi * p_occ / p[r], 1.0)
    p_empty = np.maximum((p[r] - pi * p_occ) / (1.0 - pi), _P_FLOOR)
    log_ratio = np.log(p_occ) - np.log(p_empty)
    detection = keep * reach[g] * pi * m * a[g] / p[r]
    return ForwardTerms(np.log(p), posterior, log_ratio, detection,
                        false_alarm * uniform / p)
