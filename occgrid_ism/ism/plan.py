"""
Inverse sensor models (ISM) of a nearest-target sensor: exact, sectoral and brute force.

Each function returns, for every cell of a footprint, the log-likelihood ratio
``log p(z|o(c)) / p(z|e(c))`` (eq 2 in log-odds form): the amount a reading adds to the cell's
log-odds in independent-ISM Bayesian fusion. ``sigmoid(llr + logit(prior))`` is ``P(o(c)|z)``.

``exact_ism`` and ``sectoral_ism`` evaluate eq 24/29 and eq 30-36 in linear time. They rest on
two facts: ``kappa`` (eq 19) is affine in ``PD``, and ``PD`` (eq 16) is additive over the
disjoint cross sections of a ring. For one ring ``R`` whose groups ``g`` (cells for the exact
ISM, sector-rings ``w_m^R`` for the sectoral one) are empty with probability ``E_g``, hold
chi-mass ``d_g`` and are occupied with ``O_g = 1 - E_g``::

    S_R    = sum over non-empty patterns T of ring R of P(T) kappa(PD(T))
           = b (1 - prod_g E_g - D_R) + a_R D_R,         D_R = sum_g d_g O_g
    A_Rg   = b (1 - h) + a_R h,   h = D_R + d_g E_g     (group g forced occupied)
    P1_R   = prod over rings R' < R of prod_g E_g        (eq 21, 33)
    p(z)   = sum_R P1_R S_R + P1_end b                   (last term: nothing in the FOV)

with ``a_R = N(z; r_R, sigma(r_R))`` and ``b = N(z; z_max, sigma_hat)``. The paper's eq 25/29
omit the "nothing in the FOV" configuration; it is included here. Every product is carried in
the log domain, since a footprint holds thousands of cells.
"""

import math

import numpy as np
from occgrid_ism import kernels
from scipy.special import logsumexp

__all__ = ['exact_ism', 'sectoral_ism', 'brute_force_ism', 'ism_groups', 'prepare_ism',
           'IsmPlan']

_TINY = 1e-300
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _check_prior(prior, n):
    if isinstance(prior, float) and 0.0 < prior < 1.0:
        return np.asarray(prior)                  # the common case, without array tests
    prior = np.asarray(prior, dtype=float)
    if prior.ndim not in (0, 1) or (prior.ndim == 1 and prior.size != n):
        raise ValueError(f'prior must be a scalar or an array of {n} cells, got shape '
                         f'{prior.shape}')
    if not np.all((prior > 0.0) & (prior < 1.0)):
        raise ValueError(f'prior must lie in the open interval (0, 1), got min '
                         f'{prior.min()!r} max {prior.max()!r}')
    return prior


def _check_z(z):
    z = float(z)
    if not math.isfinite(z):
        raise ValueError(f'z={z!r} must be finite (map +Inf to the model z_max first)')
    return z


def ism_groups(footprint, model, sectors=None):
    """
    Group the cells of a footprint for the ISM.

    Parameters
    ----------
    footprint : Footprint
        The cells of the reading.
    model : SensorModel
        Gives the chi-masses of the cross sections.
    sectors : int or None
        ``None`` for the exact ISM (each cell its own group), else the number ``B`` of uniform
        sectors (eq 30); a group is then a sector-ring ``w_m^r``.

    Returns
    -------
    group_of_cell : ndarray of int
        Index of each cell's group.
    group_ring : ndarray of int
        Ring index of each group (groups sorted by ring).
    group_mass : ndarray of float
        ``d_g``: chi-mass of all cells of the group (the lumped SM of eq 32).

    """
    return footprint.cached(('groups', model.key(), sectors),
                            lambda: _groups(footprint, model, sectors))


def _groups(footprint, model, sectors):
    mass = footprint.detection_mass(model)
    if sectors is None:
        result = (np.arange(len(footprint)), footprint.ring, mass)
    else:
        sectors = int(sectors)
        if sectors < 1:
            raise ValueError(f'sectors={sectors!r} must be a positive integer')
        label = footprint.ring * sectors + footprint.sector(model.fov, sectors)
        step = np.diff(label)
        if np.all(step >= 0):
            # Sorted by ring then bearing (as from_grid builds them): groups are runs.
            group_of_cell = np.concatenate(([0], np.cumsum(step > 0)))
            labels = label[np.concatenate(([0], np.flatnonzero(step) + 1))]
        else:
            labels, group_of_cell = np.unique(label, return_inverse=True)
        group_mass = np.bincount(group_of_cell, mass, minlength=labels.size)
        result = (group_of_cell.reshape(-1), labels // sectors, group_mass)
    return result


class IsmPlan:
    """
    The ISM of one footprint, model, grouping and prior, ready for any reading ``z``.

    Everything that does not depend on ``z`` is computed once here; a reading then costs a few
    passes over the rings and one affine evaluation per item (a group when the prior is uniform,
    else a cell). Fixed sensors keep their plan. Build it with :func:`prepare_ism`, or with
    :meth:`sector_rings` from a table of sector-rings (as a moving sensor's disc gives it).

    Per item ``i`` of ring ``R`` (eq 24/29 for a cell, eq 34-36 for a sector-ring)::

        p(z | o(i)) ~ C_R + B_R (1 - h_i) + A_R h_i
        p(z | e(i)) ~ C_R + B_R w_i + A_R m_i + Q_R / E_i

    with ``B_R = P1_R b``, ``A_R = P1_R a_R``, ``C_R`` the sum of ``P1 S`` over the rings
    before ``R`` and ``Q_R`` that over the rings after it plus ``P1_end b``; ``h_i``, ``m_i`` are
    the ring's expected detection mass with the item forced occupied or empty, ``w_i`` the
    probability that the ring holds something that is missed. All ring terms share one scale
    (the largest), so that nothing overflows and a term that underflows is one that cannot
    matter: the posterior stays within rounding of eq 4.
    """

    def __init__(self, model, ring_range, group_ring, group_mass, prior, group_of_cell=None):
        """
        Prepare from the groups of a footprint's cells (see :func:`ism_groups`).

        Groups sorted by ring, ``group_ring`` and ``group_mass`` each. Without
        ``group_of_cell``, every cell is its own group: the exact ISM.
        """
        d_g = group_mass
        sectoral = group_of_cell is not None
        if sectoral:
            group_count = np.bincount(group_of_cell, minlength=group_ring.size)
        else:
            group_count = np.ones(group_ring.size, np.int64)
        n_rings = int(ring_range.size)
        self.n_cells = int(group_count.sum())
        self.uniform = uniform = prior.ndim == 0
        if not uniform and group_of_cell is None:
            group_of_cell = np.arange(group_ring.size)
        log_e_cell = np.log1p(-prior)
        if uniform:
            log_e_g = group_count * float(log_e_cell)
        else:
            log_e_g = np.bincount(group_of_cell, log_e_cell, minlength=group_ring.size)
        o_g = -np.expm1(log_e_g)
        e_g = np.exp(log_e_g)
        log_e_r = np.bincount(group_ring, log_e_g, minlength=n_rings)
        d_r = np.bincount(group_ring, d_g * o_g, minlength=n_rings)
        log_p1 = np.concatenate(([0.0], np.cumsum(log_e_r)))
        self.log_p1_end = float(log_p1[-1])
        log_p1 = log_p1[:-1]
        self._set_ring_terms(model, ring_range, log_p1)
        # S_R's weights: something in the ring that is missed, and the detection mass.
        self.p1_w_miss = self.p1 * np.clip(-np.expm1(log_e_r) - d_r, 0.0, None)
        self.w_hit = d_r

        # Items: one per group when the prior is uniform (all its cells share one llr),
        # else one per cell; either way sorted by ring. Items reach their cells by a repeat
        # (groups are runs of cells), a gather, or not at all (items are the cells).
        self.cell_item = self.cell_run = None
        if uniform:
            item_group = np.arange(group_ring.size)
            log_e_item = np.full(group_ring.size, float(log_e_cell))
            if sectoral and np.all(np.diff(group_of_cell) >= 0):
                self.cell_run = group_count
            elif sectoral:
                self.cell_item = group_of_cell
        else:
            item_group = group_of_cell
            log_e_item = log_e_cell
        item_ring = group_ring[item_group]
        self.ring_items = np.bincount(item_ring, minlength=n_rings)
        d_i, e_gi, o_gi = d_g[item_group], e_g[item_group], o_g[item_group]
        d_r_i = d_r[item_ring]
        # Item forced occupied: its group is occupied, h = D_R + d_g E_g (A_Rg).
        self.h = d_r_i + d_i * e_gi
        # Item forced empty: its group is occupied with probability 1 - E_g / E_i.
        ratio_g = np.exp(log_e_g[item_group] - log_e_item)
        self.m = np.clip(d_r_i - d_i * o_gi + d_i * (1.0 - ratio_g), 0.0, None)
        if uniform:
            # All items of a ring share E_i, so w_i + m_i is the ring's: p(z|e) is affine in m.
            self.miss_keep = -np.expm1(log_e_r - float(log_e_cell))
        else:
            self.one_minus_h = np.clip(1.0 - self.h, 0.0, None)
            self.w = np.clip(-np.expm1(log_e_r[item_ring] - log_e_item) - self.m, 0.0, None)
        # Q_R / E_i, scaled by the largest 1 / E_i so that it stays <= Q_R.
        self.min_log_e = float(log_e_item.min()) if log_e_item.size else 0.0
        self.inv_e = np.exp(self.min_log_e - log_e_item)
        self.n_items = int(item_ring.size)
        self._form = 'items' if uniform else 'general'

    @classmethod
    def sector_rings(cls, model, ring_range, count, mass, prior, cell_item=None):
        """
        Prepare the sectoral ISM (eq 34-36) of a uniform prior from a table of sector-rings.

        ``count`` and ``mass`` have shape ``(n_rings, B)``: the cells and the chi-mass ``d`` of
        each sector-ring ``w_m^R``, empty ones included (they hold no cell and change nothing).
        The cells are those of the sector-rings in table order (by ring, then sector), unless
        ``cell_item`` gives each cell's flat table index. With ``q = log(1 - P)`` for the prior
        ``P``, a sector-ring of ``n`` cells is empty with probability ``E = exp(n q)``, and
        ``E / (1 - P)`` once one of its cells is forced empty: that makes the plan the general
        one's, by whole-table operations instead of per-group bookkeeping. ``1 - E`` comes from
        a table over ``n`` (one per prior, shared), not from a transcendental per sector-ring.
        """
        plan = cls.__new__(cls)
        p = float(prior)
        q = math.log1p(-p)
        n_rings = int(ring_range.size)
        count, mass = count.T, mass.T         # (B, n_rings): whole rows of rings at a time
        if kernels.enabled() and n_rings and cell_item is None:
            return plan._compiled_table(model, ring_range, count, mass, p, q)
        ring_count = count.sum(axis=0)
        cum = np.add.accumulate(ring_count)
        table = _occupied_table(q, int(cum[-1]) + 1 if n_rings else 1)
        o_g = table[count]                    # -expm1(count q)
        e_g = 1.0 - o_g
        log_e_r = ring_count * q
        o_g *= mass
        d_r = o_g.sum(axis=0)
        # P1_R (eq 21, 33): every ring before R empty.
        cum -= ring_count
        log_p1 = cum * q
        plan.log_p1_end = float(log_p1[-1] + log_e_r[-1]) if n_rings else 0.0
        plan._set_ring_terms(model, ring_range, log_p1)
        _set_miss_weights(plan, table[ring_count], d_r)
        de = np.multiply(mass, e_g, out=e_g)
        plan.h = de + d_r
        de *= p / (1.0 - p)
        plan.m = np.subtract(d_r, de, out=de)
        np.maximum(plan.m, 0.0, out=plan.m)
        log_e_r -= q
        plan.miss_keep = -np.expm1(log_e_r, out=log_e_r)
        plan.min_log_e = q
        plan.uniform = True
        plan._form = 'table'
        plan.ring_items = count.shape[0]      # one item per table entry, B per ring
        plan.n_items = int(count.size)
        plan.n_cells = int(cum[-1] + ring_count[-1]) if n_rings else 0
        plan._count = count
        if cell_item is None:
            plan.cell_run, plan.cell_item = count.T.reshape(-1), None
        else:
            plan.cell_run, plan.cell_item = None, cell_item
        return plan

    def _compiled_table(self, model, ring_range, count, mass, p, q):
        """:meth:`sector_rings` for the compiled kernels: the plan's arrays when first needed."""
        count, mass = np.ascontiguousarray(count), np.ascontiguousarray(mass)
        self._log_miss_density = model.log_miss_density
        self.ring_range, self.n_rings = ring_range, int(ring_range.size)
        self.inv_sigma, log_sigma = _ring_constants(model, ring_range)
        n_cells = int(count.sum())
        # A float32 reading computes plan and ratios in one kernel call (_cell_llr_compiled);
        # anything else computes the plan's arrays first (_plan_arrays).
        self._pending = (count, mass, q, p / (1.0 - p), _occupied_table(q, n_cells + 1),
                         log_sigma)
        self.min_log_e = q
        self.uniform = True
        self._form = 'table'
        self.ring_items = count.shape[0]
        self.n_items = int(count.size)
        self.n_cells = n_cells
        self._count = count
        self.cell_run, self.cell_item = count.T.reshape(-1), None
        return self

    def _plan_arrays(self):
        """Compute the arrays a compiled sector-ring plan left for later, if it did."""
        pending = self.__dict__.pop('_pending', None)
        if pending is not None:
            arrays = kernels.kernels().table_plan(*pending, _LOG_SQRT_2PI)
            (self.p1, self.log_norm, self.w_hit, self.p1_w_miss, self.miss_keep, self.h,
             self.m, self.log_p1_end) = arrays[:8]

    @classmethod
    def cells(cls, model, ring_range, ring_size, mass, prior):
        """
        Prepare the exact ISM (eq 24, 29) of a uniform prior: every cell its own item.

        ``ring_size`` counts the cells of each ring index, ``mass`` is each cell's chi-mass
        ``d_i`` (cells sorted by ring). With the prior ``P``, ``E = 1 - P`` and ``O = P``, a
        ring ``R`` of ``n_R`` cells is empty with probability ``E^n_R`` and holds the expected
        detection mass ``D_R = O sum d_i``; forcing cell ``i`` occupied makes it
        ``h_i = D_R + E d_i``, forcing it empty ``m_i = D_R - O d_i``. Both are affine in
        ``d_i`` with per-ring coefficients, so a reading costs per cell two affine terms, a
        division and a logarithm (:meth:`cell_llr`), and nothing here is per cell but one sum
        per ring. ``m_i >= 0`` holds in floating point too, since ``sum d >= d_i``.
        """
        plan = cls.__new__(cls)
        q = math.log1p(-float(prior))
        n_rings = int(ring_range.size)
        o_cell, e_cell = -math.expm1(q), math.exp(q)
        if kernels.enabled() and n_rings:
            plan._log_miss_density = model.log_miss_density
            plan.ring_range, plan.n_rings = ring_range, n_rings
            plan.inv_sigma, log_sigma = _ring_constants(model, ring_range)
            table = _occupied_table(q, int(ring_size.max()) + 1)
            (plan.p1, plan.log_norm, plan.w_hit, plan.p1_w_miss, plan.miss_keep,
             plan.log_p1_end) = kernels.kernels().cells_plan(
                ring_size, mass, q, o_cell, table, log_sigma, _LOG_SQRT_2PI)
        else:
            plan._numpy_cells(model, ring_range, ring_size, mass, q, o_cell)
        plan.min_log_e = q
        plan.uniform = True
        plan._form = 'cells'
        plan._d = mass
        plan._e_o = (e_cell, -o_cell)
        plan.ring_items = ring_size
        plan.n_items = plan.n_cells = int(mass.size)
        plan.cell_run = plan.cell_item = None
        return plan

    def _numpy_cells(self, model, ring_range, ring_size, mass, q, o_cell):
        """Compute the per-ring arrays of :meth:`cells` by whole-array operations."""
        plan, n_rings = self, int(ring_range.size)
        held = np.flatnonzero(ring_size)
        ring_mass = np.zeros(n_rings)
        if held.size:
            start = np.add.accumulate(ring_size) - ring_size
            ring_mass[held] = np.add.reduceat(mass, start[held])
        d_r = ring_mass
        d_r *= o_cell
        cum = np.add.accumulate(ring_size)
        log_e_r = ring_size * q
        cum -= ring_size
        log_p1 = cum * q
        plan.log_p1_end = float(log_p1[-1] + log_e_r[-1]) if n_rings else 0.0
        plan._set_ring_terms(model, ring_range, log_p1)
        table = _occupied_table(q, int(ring_size.max()) + 1 if n_rings else 1)
        _set_miss_weights(plan, table[ring_size], d_r)
        log_e_r -= q
        plan.miss_keep = -np.expm1(log_e_r, out=log_e_r)

    def _set_ring_terms(self, model, ring_range, log_p1):
        """Keep eq 7's ring terms, P1 folded in: log(P1_R / sigma_R / sqrt(2 pi)), 1 / sigma_R."""
        self._log_miss_density = model.log_miss_density
        self.ring_range = ring_range
        self.n_rings = int(ring_range.size)
        self.inv_sigma, log_sigma = _ring_constants(model, ring_range)
        self.log_norm = log_p1 - log_sigma
        self.log_norm -= _LOG_SQRT_2PI
        self.p1 = np.exp(log_p1)

    def _ring_terms(self, z):
        """``C, B, A, Q / min E`` per ring on one common scale, or ``None`` if z is impossible."""
        u = (z - self.ring_range) * self.inv_sigma
        u *= u
        u *= -0.5
        log_a = np.add(u, self.log_norm, out=u)
        lb = self._log_miss_density(z)
        # log_p1 is 0 at the first ring, so lb is the largest miss term.
        top = max(float(log_a.max()), lb)
        if not math.isfinite(top):
            return None
        log_a -= top
        a = np.exp(log_a, out=log_a)
        beta = math.exp(lb - top)
        b = self.p1 * beta
        s = a * self.w_hit
        s += beta * self.p1_w_miss
        n = self.n_rings
        c = np.empty(n)
        c[0] = 0.0
        np.add.accumulate(s[:-1], out=c[1:])
        # Sum over the rings after R plus "nothing in the FOV", accumulated from the far end so
        # that a small tail is never the difference of two large sums.
        tail = np.empty(n)
        tail[0] = beta * math.exp(self.log_p1_end)
        np.add.accumulate(s[:0:-1], out=tail[1:])
        tail[1:] += tail[0]
        q = tail[::-1]
        q *= math.exp(-self.min_log_e)
        return c, b, a, q

    def item_llr(self, z):
        """Log-likelihood ratio per item (group or cell) for reading ``z``."""
        return self._item_llr(z).reshape(-1)

    def _item_llr(self, z):
        """:meth:`item_llr`, for a sector-ring table as an ``(n_rings, B)`` view."""
        self._plan_arrays()
        terms = self._ring_terms(z)
        if terms is None:
            # No configuration can produce z (its density underflows everywhere): no evidence.
            return np.zeros(self.n_items)
        c, b, a, q = terms
        form = self._form
        if form == 'general':
            coef = np.stack((c, b, a, q))
            k = np.repeat(coef, self.ring_items, axis=1)
            x = k[0] + k[1] * self.one_minus_h + k[2] * self.h
            y = k[0] + k[1] * self.w + k[2] * self.m + k[3] * self.inv_e
        else:
            # p(z|o) = C + B + (A - B) h and p(z|e) = C + B miss_keep + Q + (A - B) m.
            k0 = c + b
            k1 = np.subtract(a, b, out=a)
            k2 = np.multiply(b, self.miss_keep, out=b)
            k2 += c
            k2 += q
            if form == 'table':
                x = k1 * self.h                   # (B, n_rings)
                x += k0
                y = k1 * self.m
                y += k2
            elif form == 'items':
                k = np.repeat(np.stack((k0, k1, k2)), self.ring_items, axis=1)
                x = k[1] * self.h
                x += k[0]
                y = k[1] * self.m
                y += k[2]
            else:
                # Cells: h = D + E d and m = D - O d, so x = k0 + k1 D + k1 E d, and y alike.
                d_r = self.w_hit
                coef = np.empty((4, self.n_rings))
                np.multiply(k1, d_r, out=coef[0])
                np.add(coef[0], k2, out=coef[2])
                coef[0] += k0
                np.multiply(k1, self._e_o[0], out=coef[1])
                np.multiply(k1, self._e_o[1], out=coef[3])
                k = np.repeat(coef, self.ring_items, axis=1)
                x = np.multiply(k[1], self._d, out=k[1])
                x += k[0]
                y = np.multiply(k[3], self._d, out=k[3])
                y += k[2]
        np.maximum(x, _TINY, out=x)
        np.maximum(y, _TINY, out=y)
        x /= y
        llr = np.log(x, out=x)
        return llr.T if form == 'table' else llr

    def cell_llr(self, z, dtype=np.float64):
        """Return the log-likelihood ratio of each cell for reading ``z`` (eq 2), in ``dtype``."""
        if kernels.enabled() and np.dtype(dtype) == np.float32 and (
                self._form == 'cells' or (self._form == 'table' and self.cell_run is not None)):
            return self._cell_llr_compiled(z)
        llr = self._item_llr(z).astype(dtype, order='C', copy=False).reshape(-1)
        if self.cell_run is not None:
            return np.repeat(llr, self.cell_run)
        if self.cell_item is not None:
            return llr[self.cell_item]
        return llr

    def _cell_llr_compiled(self, z):
        """:meth:`cell_llr` in float32 by the compiled kernels (:mod:`occgrid_ism.kernels`)."""
        space = kernels.kernels()
        pending = self.__dict__.get('_pending')
        if pending is not None and self.__dict__.setdefault('_readings', 0) > 0:
            self._plan_arrays()                   # a plan read again (a fixed sensor's): keep it
        elif pending is not None:
            self._readings = 1
            return space.table_reading(*pending, _LOG_SQRT_2PI, float(z), self.ring_range,
                                       self.inv_sigma,
                                       float(self._log_miss_density(float(z))), self.min_log_e)
        terms = (float(z), self.ring_range, self.inv_sigma, self.log_norm,
                 float(self._log_miss_density(float(z))), self.p1, self.w_hit, self.p1_w_miss,
                 self.log_p1_end, self.min_log_e, self.miss_keep)
        if self._form == 'cells':
            # The ratios from the kernel, their logarithm by numpy's vectorised log.
            ratio = space.cells_llr(*terms, self.ring_items, self._d, self._e_o[0],
                                    self._e_o[1])
            return np.log(ratio, out=ratio).astype(np.float32)
        return space.table_llr(*terms, np.ascontiguousarray(self.h),
                               np.ascontiguousarray(self.m), np.ascontiguousarray(self._count))


def _set_miss_weights(plan, occupied, d_r):
    """
    Set a plan's per-ring weights of a miss and of a hit (eq 21, 33).

    ``occupied`` is, per ring, the chance that some cell of the ring is occupied (a fresh array
    the plan keeps); ``d_r`` the ring's detection mass. A ring misses with what is occupied
    beyond its detection, weighted by the chance every ring before it is empty.
    """
    occupied -= d_r
    np.maximum(occupied, 0.0, out=occupied)
    occupied *= plan.p1
    plan.p1_w_miss = occupied
    plan.w_hit = d_r


def _occupied_table(q, size):
    """
    Return ``-expm1(k q)`` for ``k = 0 .. size - 1`` at least, shared by every plan of ``q``.

    With ``q = log(1 - P)``, entry ``k`` is the probability that ``k`` cells of prior ``P``
    hold something. The table grows to the largest ``k`` asked for; a few priors are kept.
    """
    table = _OCCUPIED_TABLES.get(q)
    if table is None or table.size < size:
        grown = max(int(size), 256 if table is None else 2 * table.size)
        table = -np.expm1(np.arange(grown) * q)
        table.flags.writeable = False
        if q not in _OCCUPIED_TABLES and len(_OCCUPIED_TABLES) >= 8:
            _OCCUPIED_TABLES.pop(next(iter(_OCCUPIED_TABLES)))
        _OCCUPIED_TABLES[q] = table
    return table


_OCCUPIED_TABLES = {}


def _ring_constants(model, ring_range):
    """``1 / sigma_R`` and ``log sigma_R`` of a model's rings, kept for the ring arrays seen."""
    key = (model.key(), id(ring_range))
    hit = _RING_CONSTANTS.get(key)
    if hit is None or hit[0] is not ring_range:
        sigma = model.sigma(ring_range)
        hit = (ring_range, 1.0 / sigma, np.log(sigma))
        if len(_RING_CONSTANTS) >= 64:
            _RING_CONSTANTS.pop(next(iter(_RING_CONSTANTS)))
        _RING_CONSTANTS[key] = hit
    return hit[1], hit[2]


_RING_CONSTANTS = {}


def prepare_ism(model, footprint, prior, sectors=None):
    """
    Prepare the exact (``sectors=None``) or sectoral ISM of a footprint for any reading.

    A scalar prior's plan is cached on the footprint, so a fixed sensor builds it once.

    Returns
    -------
    IsmPlan
        ``plan.cell_llr(z)`` gives what :func:`exact_ism` / :func:`sectoral_ism` give.

    """
    prior = _check_prior(prior, len(footprint))
    if sectors is not None:
        sectors = int(sectors)
    if prior.ndim:                               # a prior per cell: a plan of its own
        group_of_cell, group_ring, group_mass = ism_groups(footprint, model, sectors)
        return IsmPlan(model, footprint.ring_range, group_ring, group_mass, prior,
                       group_of_cell=None if sectors is None else group_of_cell)
    if sectors is not None:
        return footprint.cached(('plan', model.key(), sectors, float(prior)),
                                lambda: _sector_ring_plan(model, footprint, float(prior),
                                                          sectors))
    return footprint.cached(('plan', model.key(), None, float(prior)),
                            lambda: IsmPlan.cells(model, footprint.ring_range,
                                                  footprint.ring_counts(),
                                                  footprint.detection_mass(model),
                                                  float(prior)))


def _sector_ring_plan(model, footprint, prior, sectors):
    """Plan of the sectoral ISM of a uniform prior, from the footprint's table of sector-rings."""
    shape = (footprint.n_rings, sectors)
    entry = footprint.ring * sectors + footprint.sector(model.fov, sectors)
    count = np.bincount(entry, minlength=shape[0] * shape[1]).reshape(shape)
    mass = np.bincount(entry, footprint.detection_mass(model),
                       minlength=shape[0] * shape[1]).reshape(shape)
    # Footprints sorted by ring then bearing (as from_grid builds them) list their cells in
    # table order; others reach their entry by a gather.
    ordered = entry.size < 2 or bool(np.all(entry[1:] >= entry[:-1]))
    return IsmPlan.sector_rings(model, footprint.ring_range, count, mass, prior,
                                cell_item=None if ordered else entry)


def _linear_ism(model, footprint, z, prior, sectors):
    z = _check_z(z)
    if len(footprint) == 0:
        _check_prior(prior, 0)
        return np.empty(0)
    return prepare_ism(model, footprint, prior, sectors).cell_llr(z)


def exact_ism(model, footprint, z, prior):
    """
    Exact ISM of eq 2, 24 and 29 (with "nothing in the FOV"), in linear time.

    Parameters
    ----------
    model : SensorModel
        The sensor model (eq 7-16).
    footprint : Footprint
        The cells of the reading.
    z : float
        The reading, metres (finite; a ``+Inf`` "no return" is passed as ``model.z_max``).
    prior : float or array_like
        ``P(o(c))`` before the reading, scalar or per cell, in (0, 1).

    Returns
    -------
    ndarray
        ``log p(z|o(c)) / p(z|e(c))`` per cell of the footprint.

    """
    return _linear_ism(model, footprint, z, prior, None)


def sectoral_ism(model, footprint, z, prior, sectors):
    """
    Sectoral ISM of eq 30-36: ``B = sectors`` uniform sectors, lumped sector-rings.

    A sector-ring is occupied if any of its cells is, and then contributes the chi-mass of all
    its cells. ``B = 1`` lumps whole rings; ``B`` so large that no sector-ring holds two cells
    gives back ``exact_ism``. Parameters and return value as for :func:`exact_ism`.
    """
    return _linear_ism(model, footprint, z, prior, int(sectors))


def brute_force_ism(model, footprint, z, prior, sectors=None):
    """
    ISM by enumeration of all ``2^N`` grid configurations (eq 3-4): the reference.

    With ``sectors=B`` the SM of each configuration is the lumped sectoral one (eq 31-32).
    Refuses ``N > 20``.
    """
    z = _check_z(z)
    n = len(footprint)
    if n > 20:
        raise ValueError(f'brute force enumerates 2^N configurations; N={n} > 20 is refused')
    prior = np.broadcast_to(_check_prior(prior, n), (n,)).astype(float)
    group_of_cell, group_ring, d_g = ism_groups(footprint, model, sectors)
    ring = footprint.ring
    configs = ((np.arange(2 ** n)[:, None] >> np.arange(n)[None, :]) & 1).astype(bool)
    log_p = np.where(configs, np.log(prior), np.log1p(-prior)).sum(axis=1)
    ring_of_cell = np.where(configs, ring[None, :], np.iinfo(np.int64).max)
    nearest = ring_of_cell.min(axis=1)
    log_kappa = np.empty(configs.shape[0])
    for k in range(configs.shape[0]):
        if nearest[k] == np.iinfo(np.int64).max:
            log_kappa[k] = model.log_miss_density(z)
            continue
        at_nearest = configs[k] & (ring == nearest[k])
        groups = np.unique(group_of_cell[at_nearest])
        pd = min(d_g[groups].sum(), 1.0)
        log_kappa[k] = model.log_likelihood(z, footprint.ring_range[nearest[k]], pd)
    joint = log_p + log_kappa
    llr = np.empty(n)
    for i in range(n):
        occ = configs[:, i]
        log_x = logsumexp(joint[occ]) - math.log(prior[i])
        log_y = logsumexp(joint[~occ]) - math.log1p(-prior[i])
        llr[i] = log_x - log_y
    return llr
