"""Continuous phase-type fits of delays by moment matching.

:func:`fit_cph` returns a :class:`planner.timing.ph_fit.PhaseFit` holding a
:class:`planner.timing.phase_type.ContinuousPH`; :meth:`PhaseFit.at` discretises it for a step.
Two moments: one exponential phase (``scv == 1``), the two-phase Coxian (``scv >= 1/2``)
or Tijms' Erlang mixture (below). Three moments: an Erlang–Coxian chain after Osogami and
Harchol-Balter (2006). A delay that already is phase-type (a :class:`planner.timing.delays.Mixture` of Erlangs)
is returned as its own chain, method ``cph-exact``.
"""

from __future__ import annotations

import math

import numpy as np

from planner.core.errors import ModelError
from planner.timing.delays import Delay, Exponential, Mixture, phase_type_of
from planner.timing.ph_fit import PhaseFit, _check_delay, _moment_fields
from planner.timing.phase_type import ContinuousPH

__all__ = ["DEFAULT_CPH_MAX_PHASES", "fit_cph"]

#: Default phase cap of :func:`fit_cph` (an almost deterministic delay needs many).
DEFAULT_CPH_MAX_PHASES = 100


def _erlang_chain(rates: np.ndarray, alpha_head: tuple[float, ...]) -> ContinuousPH:
    k = rates.size
    S = np.diag(-rates)
    idx = np.arange(k - 1)
    S[idx, idx + 1] = rates[:-1]
    alpha = np.zeros(k)
    alpha[: len(alpha_head)] = alpha_head
    return ContinuousPH(alpha, S)


def _coxian2(mean: float, scv: float) -> ContinuousPH:
    """Two-phase Coxian with ``mu1 = 2/mean``, ``p = 1/(2 scv)``, ``mu2 = 1/(mean scv)`` (``scv >= 1/2``)."""
    mu1 = 2.0 / mean
    p = 1.0 / (2.0 * scv)
    mu2 = 1.0 / (mean * scv)
    S = np.array([[-mu1, p * mu1], [0.0, -mu2]])
    return ContinuousPH(np.array([1.0, 0.0]), S)


def _erlang_mixture(mean: float, scv: float, max_phases: int) -> tuple[ContinuousPH, str, str]:
    """Tijms' mixture of Erlang(k-1) and Erlang(k) with one rate, ``1/k <= scv <= 1/(k-1)``."""
    k = max(2, math.ceil(1.0 / scv - 1e-9)) if scv > 0.0 else math.inf
    if k > max_phases:
        rates = np.full(max_phases, max_phases / mean)
        note = f"scv {scv:.4g} below 1/{max_phases}: Erlang-{max_phases}, variance not matched"
        return _erlang_chain(rates, (1.0,)), "cph-erlang", note
    c = scv
    q = (k * c - math.sqrt(max(0.0, k * (1.0 + c) - k * k * c))) / (1.0 + c)
    q = min(max(q, 0.0), 1.0)
    mu = (k - q) / mean
    return _erlang_chain(np.full(int(k), mu), (1.0 - q, q)), "cph-erlang-mixture", ""


def _coxian2_three(mu1: float, mu2: float, mu3: float) -> ContinuousPH | None:
    """The two-phase Coxian matching three raw moments, or ``None`` when none does.

    With normalised moments ``m2 = mu2/mu1**2`` and ``m3 = mu3/(mu1 mu2)``, the rates are
    the roots of ``x**2 - u x + v`` divided by ``mu1``, where
    ``u = (6 - 2 m3)/(3 m2 - 2 m3)`` and ``v = (12 - 6 m2)/(m2 (3 m2 - 2 m3))``, and the
    probability of going on to phase 2 is ``p = l2 (l1 mu1 - 1) / l1``.
    """
    m2 = mu2 / (mu1 * mu1)
    m3 = mu3 / (mu1 * mu2)
    den = 3.0 * m2 - 2.0 * m3
    if abs(den) < 1e-14:
        return None
    u = (6.0 - 2.0 * m3) / den
    v = (12.0 - 6.0 * m2) / (m2 * den)
    disc = u * u - 4.0 * v
    if disc < -1e-12 or u <= 0.0:
        return None
    r = math.sqrt(max(disc, 0.0))
    l1 = (u + r) / (2.0 * mu1)
    l2 = (u - r) / (2.0 * mu1)
    if l2 <= 0.0 or l1 <= 0.0:
        return None
    p = l2 * (l1 * mu1 - 1.0) / l1
    if not (-1e-12 <= p <= 1.0 + 1e-12):
        return None
    p = min(max(p, 0.0), 1.0)
    return ContinuousPH(np.array([1.0, 0.0]), np.array([[-l1, p * l1], [0.0, -l2]]))


def _ec_for(mu1: float, mu2: float, mu3: float, n: int) -> ContinuousPH | None:
    """An Erlang(n-2) followed by a Coxian-2 matching three raw moments, or ``None``.

    The Erlang stages each last on average ``a = Var(X)/E[X]`` of the Coxian part ``X``;
    then the normalised second moment of ``X`` is fixed by ``n`` and that of the whole,
    ``m2X = ((n-3) m2 - (n-2)) / ((n-2) m2 - (n-1))``, the means follow, and ``E[X**3]``
    is what the binomial expansion of ``E[(Y + X)**3]`` leaves over.
    """
    k = n - 2
    if k == 0:
        return _coxian2_three(mu1, mu2, mu3)
    m2 = mu2 / (mu1 * mu1)
    den = (n - 2) * m2 - (n - 1)
    if abs(den) < 1e-14:
        return None
    m2x = ((n - 3) * m2 - (n - 2)) / den
    if m2x <= 1.0:
        return None
    mux = mu1 / ((n - 2) * m2x - (n - 3))
    if mux <= 0.0:
        return None
    a = (m2x - 1.0) * mux
    mu2x = m2x * mux * mux
    mu3x = mu3 - (k * (k + 1) * (k + 2) * a**3 + 3.0 * k * (k + 1) * a * a * mux + 3.0 * k * a * mu2x)
    if mu3x <= 0.0:
        return None
    cox = _coxian2_three(mux, mu2x, mu3x)
    if cox is None:
        return None
    K = k + 2
    S = np.zeros((K, K))
    idx = np.arange(k)
    S[idx, idx] = -1.0 / a
    S[idx, idx + 1] = 1.0 / a
    S[k:, k:] = cox.S
    alpha = np.zeros(K)
    alpha[0] = 1.0
    return ContinuousPH(alpha, S)


def _moments_close(ph: ContinuousPH, mus: tuple[float, ...], tol: float = 1e-6) -> bool:
    return all(abs(ph.moment(i + 1) - mu) <= tol * abs(mu) for i, mu in enumerate(mus))


def _fit_ec(delay: Delay, max_phases: int) -> tuple[ContinuousPH, str, str]:
    """Erlang–Coxian three-moment fit (after Osogami and Harchol-Balter 2006).

    With normalised moments ``m2 = mu2/mu1**2`` and ``m3 = mu3/(mu1 mu2)``: distributions
    below the Erlang line ``m3 = 2 m2 - 1`` (lighter tails than an Erlang with the same
    variability: uniform, Weibull with shape >= 2) need a mass at zero ``1 - p`` with
    ``p = 1/(2 m2 - m3)``, which puts the conditional ``W = X | X > 0`` on the line; on
    the borders ``1/(m2 - 1)`` integer the EC needs ``p = (m2**2 + 2 m2 - 1)/(2 m2**2)``.
    The candidates are tried largest ``p`` first, each with the fewest phases that work.
    """
    mus = (delay.moment(1), delay.moment(2), delay.moment(3))
    m2 = mus[1] / mus[0] ** 2
    m3 = mus[2] / (mus[0] * mus[1])
    candidates = [1.0]
    if m3 < 2.0 * m2 - 1.0:
        candidates += [1.0 / (2.0 * m2 - m3) * (1.0 - eps) for eps in (0.0, 1e-6, 1e-4, 1e-3, 1e-2)]
    candidates += [1.0 - eps for eps in (1e-6, 1e-4, 1e-3, 1e-2)]
    candidates.append((m2 * m2 + 2.0 * m2 - 1.0) / (2.0 * m2 * m2))
    candidates += list(np.linspace(0.99, 0.5, 50))
    for p in candidates:
        if not (0.0 < p <= 1.0):
            continue
        for n in range(2, max_phases + 1):
            ph = _ec_for(mus[0] / p, mus[1] / p, mus[2] / p, n)
            if ph is None:
                continue
            full = ph if p == 1.0 else ContinuousPH(ph.alpha * p, ph.S)
            if _moments_close(full, mus):
                note = "" if p == 1.0 else f"mass {1.0 - p:.3g} at zero (fires at the first step)"
                return full, "cph-ec", note
    scv = delay.scv()
    if scv < 0.5:
        ph, method, note = _erlang_mixture(mus[0], scv, max_phases)
    else:
        ph, method, note = _coxian2(mus[0], scv), "cph-coxian2", ""
    return ph, method, (note + "; " if note else "") + "no EC matches the third moment: two moments only"


def fit_cph(
    delay: Delay,
    moments: int = 2,
    *,
    max_phases: int = DEFAULT_CPH_MAX_PHASES,
    dt: float | None = None,
) -> PhaseFit:
    """Fit a continuous phase-type distribution to a delay by moment matching.

    * ``moments=1``: the exponential with the same mean.
    * ``moments=2``: an exponential when ``scv == 1`` (one phase, exact for an
      exponential delay); the two-phase Coxian ``mu1 = 2/m``, ``p = 1/(2 scv)``,
      ``mu2 = 1/(m scv)`` when ``scv >= 1/2``; below, Tijms' mixture of Erlang(k-1) and
      Erlang(k) with a common rate, ``1/k <= scv <= 1/(k-1)``.
    * a phase-type delay (a :class:`planner.timing.delays.Mixture` of exponentials and Erlangs) with at most
      ``max_phases`` phases and ``moments >= 2``: its own chain (every moment matches).
    * ``moments=3``: an Erlang–Coxian (EC) distribution, Osogami and Harchol-Balter
      (Performance Evaluation 63, 2006): ``n - 2`` Erlang stages then a two-phase Coxian,
      with the fewest phases ``n`` that match the first three moments; if none does
      without it, a mass at zero (as in their Complete solution).

    An almost deterministic delay needs about ``1/scv`` phases; beyond ``max_phases`` the
    fit is an Erlang with ``max_phases`` stages and the variance is not matched (see
    ``note``).

    Args:
        delay: the delay.
        moments: how many moments to match, 1, 2 or 3.
        max_phases: the most phases allowed (at least 2).
        dt: if given, return the fit discretised at this step (``PhaseFit.at(dt)``).

    Returns:
        The fit; ``ph`` is ``None`` unless ``dt`` was given.

    Raises:
        ModelError: if ``delay`` is not a Delay, ``moments`` is not 1, 2 or 3,
            ``max_phases`` is not an integer >= 2, or ``dt`` is not a positive number.
    """
    delay = _check_delay(delay)
    if moments not in (1, 2, 3) or isinstance(moments, bool):
        raise ModelError(f"fit_cph: moments must be 1, 2 or 3, got {moments!r}")
    if isinstance(max_phases, bool) or not isinstance(max_phases, int | np.integer) or max_phases < 2:
        raise ModelError(f"fit_cph: max_phases must be an integer >= 2, got {max_phases!r}")
    mean, scv = delay.mean(), delay.scv()
    note = ""
    own = phase_type_of(delay) if isinstance(delay, Mixture) else None
    if own is not None and moments >= 2 and own.n_phases <= max_phases:
        cph = own
        method = "cph-exact"
    elif moments == 1 or abs(scv - 1.0) <= 1e-9 or isinstance(delay, Exponential):
        cph = ContinuousPH(np.ones(1), np.array([[-1.0 / mean]]))
        method = "cph-exponential"
    elif moments == 2 and scv >= 0.5:
        cph, method = _coxian2(mean, scv), "cph-coxian2"
    elif moments == 2:
        cph, method, note = _erlang_mixture(mean, scv, int(max_phases))
    else:
        cph, method, note = _fit_ec(delay, int(max_phases))
    fit = PhaseFit(
        ph=None,
        method=method,
        n_phases=cph.n_phases,
        **_moment_fields(delay, cph.mean(), cph.var()),
        ks=None,
        dt=None,
        cph=cph,
        delay=delay,
        note=note,
    )
    return fit if dt is None else fit.at(dt)
