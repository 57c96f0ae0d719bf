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
from scipy.special import logsumexp

__all__ = ['exact_ism', 'sectoral_ism', 'brute_force_ism', 'ism_groups']

_TINY = 1e-300


def _check_prior(prior, n):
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
    key = ('groups', model.key(), sectors)
    cache = footprint._cache
    if key in cache:
        return cache[key]
    mass = footprint.detection_mass(model)
    if sectors is None:
        result = (np.arange(len(footprint)), footprint.ring, mass)
    else:
        sectors = int(sectors)
        if sectors < 1:
            raise ValueError(f'sectors={sectors!r} must be a positive integer')
        label = footprint.ring * sectors + footprint.sector(model.fov, sectors)
        labels, group_of_cell = np.unique(label, return_inverse=True)
        group_mass = np.bincount(group_of_cell, mass, minlength=labels.size)
        result = (group_of_cell.reshape(-1), labels // sectors, group_mass)
    cache[key] = result
    return result


class _Prepared:
    """
    Everything about one (footprint, model, grouping, prior) that does not depend on ``z``.

    The ISM of a reading then costs a few passes over the rings and one affine evaluation per
    item (a group when the prior is uniform, else a cell): fixed sensors pay this once.
    """

    def __init__(self, footprint, model, sectors, prior):
        group_of_cell, group_ring, d_g = ism_groups(footprint, model, sectors)
        n_rings = footprint.n_rings
        uniform = prior.ndim == 0
        log_e_cell = np.log1p(-prior)
        if uniform:
            log_e_g = np.bincount(group_of_cell, minlength=group_ring.size) * float(log_e_cell)
        else:
            log_e_g = np.bincount(group_of_cell, log_e_cell, minlength=group_ring.size)
        o_g = -np.expm1(log_e_g)
        e_g = np.exp(log_e_g)
        log_e_r = np.bincount(group_ring, log_e_g, minlength=n_rings)
        d_r = np.bincount(group_ring, d_g * o_g, minlength=n_rings)
        log_p1 = np.concatenate(([0.0], np.cumsum(log_e_r)))
        self.log_p1 = log_p1[:-1]
        self.log_p1_end = log_p1[-1]
        with np.errstate(divide='ignore'):
            self.log_w_miss = np.log(np.clip(-np.expm1(log_e_r) - d_r, 0.0, None))
            self.log_w_hit = np.log(d_r)

        # Items: one per group when the prior is uniform (all its cells share one llr),
        # else one per cell.
        if uniform:
            item_group = np.arange(group_ring.size)
            log_e_item = np.full(group_ring.size, float(log_e_cell))
            self.cell_item = group_of_cell if sectors is not None else None
        else:
            item_group = group_of_cell
            log_e_item = log_e_cell
            self.cell_item = None
        self.item_ring = group_ring[item_group]
        d_i, e_gi, o_gi = d_g[item_group], e_g[item_group], o_g[item_group]
        d_r_i = d_r[self.item_ring]
        # Cell forced occupied: its group is occupied, h = D_R + d_g E_g (A_Rg).
        self.h = d_r_i + d_i * e_gi
        # Cell forced empty: its group is occupied with 1 - E_g / E_c.
        ratio_g = np.exp(log_e_g[item_group] - log_e_item)
        d_minus = np.clip(d_r_i - d_i * o_gi + d_i * (1.0 - ratio_g), 0.0, None)
        w_minus = -np.expm1(log_e_r[self.item_ring] - log_e_item) - d_minus
        self.d_minus = d_minus
        self.w_minus = np.clip(w_minus, 0.0, None)
        self.min_log_e = float(log_e_item.min()) if log_e_item.size else 0.0
        self.inv_e = np.exp(self.min_log_e - log_e_item)
        self.n_rings = n_rings
        self.ring_range = footprint.ring_range

    def llr(self, model, z):
        """Per-item log-likelihood ratio for reading ``z``."""
        la = model.log_detection_density(z, self.ring_range)
        lb = float(model.log_miss_density(z))
        log_s = np.logaddexp(lb + self.log_w_miss, la + self.log_w_hit)
        t = self.log_p1 + log_s
        log_c = np.logaddexp.accumulate(np.concatenate(([-np.inf], t[:-1])))
        tail = np.logaddexp.accumulate(
            np.concatenate(([self.log_p1_end + lb], t[::-1])))
        log_q_next = tail[self.n_rings - 1::-1]          # log of sum over R' > R, plus P1_end b
        m_x = np.maximum(log_c, self.log_p1 + np.maximum(la, lb))
        m_y = np.maximum(m_x, log_q_next - self.min_log_e)
        # Ring coefficients, scaled by exp(-m) so that nothing over- or underflows.
        cx = np.exp(log_c - m_x)
        bx = np.exp(self.log_p1 + lb - m_x)
        ax = np.exp(self.log_p1 + la - m_x)
        cy = np.exp(log_c - m_y)
        by = np.exp(self.log_p1 + lb - m_y)
        ay = np.exp(self.log_p1 + la - m_y)
        qy = np.exp(log_q_next - self.min_log_e - m_y)
        r = self.item_ring
        x = (cx + bx)[r] + (ax - bx)[r] * self.h
        y = cy[r] + by[r] * self.w_minus + ay[r] * self.d_minus + qy[r] * self.inv_e
        np.maximum(x, _TINY, out=x)
        np.maximum(y, _TINY, out=y)
        return np.log(x / y) + (m_x - m_y)[r]


def _prepared(footprint, model, sectors, prior):
    if prior.ndim:
        return _Prepared(footprint, model, sectors, prior)
    key = ('prepared', model.key(), sectors, float(prior))
    cache = footprint._cache
    if key not in cache:
        cache[key] = _Prepared(footprint, model, sectors, prior)
    return cache[key]


def _linear_ism(model, footprint, z, prior, sectors):
    z = _check_z(z)
    prior = _check_prior(prior, len(footprint))
    if len(footprint) == 0:
        return np.empty(0)
    plan = _prepared(footprint, model, sectors, prior)
    llr = plan.llr(model, z)
    if plan.cell_item is not None:
        llr = llr[plan.cell_item]
    return llr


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
