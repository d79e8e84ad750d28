"""Local identifiability of fitted parameters, and a least-squares polish.

Given the weighted residual vector r(x) of a fit (its sum of squares is the objective) at the
optimum x, :func:`analyse` linearises r around x and reports what the data determine:

- the Jacobian J = dr/dx by finite differences (central or forward), step rule below;
- scaled sensitivities S = dr/d ln x = J * x (units of r per relative change of x);
- the Fisher matrix J^T J, the covariance s^2 (J^T J)^-1 with s^2 = SSR/(m - n), standard
  errors (parameter units and relative to |x|) and the correlation matrix;
- warnings: a parameter that has no effect on r or whose relative standard error exceeds 50 %
  is "not identifiable from these cases"; a pair with |correlation| > 0.95 is "not separable"
  (only a combination is determined, e.g. AC- and DC-side friction when the clutches never
  freewheel).

Step rule: h_j = rel_step * scale_j with scale_j = max(|x_j|, 0.01*(hi_j - lo_j)), so a
parameter at zero still gets a step proportional to its range.  Central differences use
x_j +- h_j; where one side would leave [lo_j, hi_j] the difference becomes one-sided with the
same h_j towards the side with room (and h_j shrinks to that room if neither side has enough),
so the residual is never evaluated outside the bounds.  The default rel_step = 1e-3 is large
by finite-difference standards on purpose: residuals from an adaptive ODE solver carry noise
near its tolerance (~1e-6 relative), which a step near sqrt(eps) would amplify into the
derivatives, while standard errors need only two or three digits.

The inverse goes through an SVD of the column-scaled Jacobian J*diag(scale), so a singular
Fisher matrix yields warnings, not an exception: singular values below rcond * s_max count as
zero; a parameter with a component along such a direction gets an infinite standard error; the
correlations come from the inverse with those singular values raised to rcond * s_max, i.e. the
near-singular limit, where the lost direction dominates (two parameters entering only as their
sum correlate at -1, not at the +1 a plain pseudo-inverse would give).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError, SimulationError

Residual = Callable[[np.ndarray], ArrayLike]
Mapper = Callable[[Callable[[np.ndarray], Any], Iterable[np.ndarray]], Iterable[Any]]


@dataclass
class IdentifiabilityResult:
    """What a fit's data determine about its parameters near the optimum ``x``.

    Arrays are indexed like ``names``.  ``jacobian`` (m, n): dr/dx [residual units per
    parameter unit]; ``sensitivity`` (m, n): dr/d ln x; ``fisher``: J^T J; ``covariance``
    (n, n): s^2 (J^T J)^-1 [parameter units squared], inf in the rows and columns of parameters
    along a singular direction; ``stderr`` [parameter units]; ``rel_stderr`` = stderr/|x|
    (inf at x = 0 unless stderr is 0); ``correlation`` (n, n) in [-1, 1]; ``s2`` = SSR/(m - n)
    (NaN when m <= n); ``singular_values`` of the column-scaled Jacobian; ``warnings``: one
    sentence per finding.
    """

    names: list[str]
    x: np.ndarray
    residuals: np.ndarray
    jacobian: np.ndarray
    sensitivity: np.ndarray
    fisher: np.ndarray
    covariance: np.ndarray
    stderr: np.ndarray
    rel_stderr: np.ndarray
    correlation: np.ndarray
    ssr: float
    s2: float
    dof: int
    singular_values: np.ndarray
    warnings: list[str] = field(default_factory=list)

    def table(self) -> str:
        """Plain-text report: value, standard errors and |dr/d ln x| per parameter, the
        correlation matrix, then the warnings."""
        w = max(9, *(len(n) for n in self.names))
        sens = np.linalg.norm(self.sensitivity, axis=0)
        lines = [f"{'parameter':<{w}}  {'value':>12}  {'std error':>12}  {'rel':>8}  "
                 f"{'|dr/dlnx|':>10}"]
        for j, name in enumerate(self.names):
            rel = self.rel_stderr[j]
            rel_s = f"{100 * rel:7.3g}%" if np.isfinite(rel) else f"{'inf':>8}"
            lines.append(f"{name:<{w}}  {self.x[j]:>12.6g}  {self.stderr[j]:>12.4g}  {rel_s}  "
                         f"{sens[j]:>10.3g}")
        lines.append(f"SSR = {self.ssr:.6g}, m - n = {self.dof}, s^2 = {self.s2:.4g}")
        lines.append("correlation:")
        lines.append(" " * (w + 2) + "".join(f"{n[:7]:>8}" for n in self.names))
        for j, name in enumerate(self.names):
            lines.append(f"{name:<{w}}  " + "".join(f"{c:>8.3f}" for c in self.correlation[j]))
        lines.extend(f"warning: {msg}" for msg in self.warnings)
        return "\n".join(lines)


def _box(x: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> tuple[np.ndarray, ...]:
    x_a = np.asarray(x, dtype=float).reshape(-1)
    lo_a = np.broadcast_to(np.asarray(lo, dtype=float), x_a.shape).astype(float)
    hi_a = np.broadcast_to(np.asarray(hi, dtype=float), x_a.shape).astype(float)
    if not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a)) and np.all(lo_a < hi_a)):
        raise InputError("identifiability needs finite bounds with lo < hi for every parameter")
    if np.any(x_a < lo_a) or np.any(x_a > hi_a):
        raise InputError("identifiability: the point x lies outside its bounds")
    return x_a, lo_a, hi_a


def parameter_scale(x: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> np.ndarray:
    """scale_j = max(|x_j|, 0.01*(hi_j - lo_j)), in parameter units."""
    x_a, lo_a, hi_a = _box(x, lo, hi)
    return np.maximum(np.abs(x_a), 0.01 * (hi_a - lo_a))


def fd_jacobian(residual: Residual, x: ArrayLike, lo: ArrayLike, hi: ArrayLike, *,
                method: str = "central", rel_step: float = 1e-3,
                mapper: Mapper | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Finite-difference Jacobian of ``residual`` at ``x``, never leaving [lo, hi].

    Returns ``(J, r0)``: J (m, n) = dr/dx [residual units per parameter unit] and r0 = r(x).
    ``method`` is "central" (2n + 1 evaluations) or "forward" (n + 1); steps follow the rule
    in the module docstring.  ``mapper(f, points)`` (e.g. an executor's ``map``) evaluates the
    perturbed points, in order; default: the built-in ``map``.  A non-finite residual raises
    :class:`~mechanet.errors.SimulationError`; x outside [lo, hi], :class:`InputError`.
    """
    if method not in ("central", "forward"):
        raise InputError(f"finite-difference method must be 'central' or 'forward', "
                         f"not {method!r}")
    x_a, lo_a, hi_a = _box(x, lo, hi)
    h = rel_step * parameter_scale(x_a, lo_a, hi_a)
    room_up, room_down = hi_a - x_a, x_a - lo_a
    points: list[np.ndarray] = [x_a.copy()]
    plan: list[tuple[int, float, float]] = []     # (j, step up, step down) with up >= down
    for j in range(x_a.size):
        if method == "central" and h[j] <= room_up[j] and h[j] <= room_down[j]:
            up, down = h[j], -h[j]
        elif h[j] <= room_up[j] or room_up[j] >= room_down[j]:
            up, down = min(h[j], room_up[j]), 0.0
        else:
            up, down = 0.0, -min(h[j], room_down[j])
        plan.append((j, up, down))
        for step in (up, down):
            if step != 0.0:
                p = x_a.copy()
                p[j] += step
                points.append(p)
    values = list((mapper or map)(residual, points))
    r0 = np.asarray(values[0], dtype=float).reshape(-1)
    J = np.empty((r0.size, x_a.size))
    k = 1
    for j, up, down in plan:
        r_up = r_down = r0
        if up != 0.0:
            r_up, k = np.asarray(values[k], dtype=float).reshape(-1), k + 1
        if down != 0.0:
            r_down, k = np.asarray(values[k], dtype=float).reshape(-1), k + 1
        if r_up.shape != r0.shape or r_down.shape != r0.shape:
            raise ValueError("residual() returned vectors of different lengths")
        # The step actually taken (x + h may round); keeps the quotient consistent.
        span = (x_a[j] + up) - (x_a[j] + down)
        J[:, j] = (r_up - r_down) / span if span > 0 else 0.0
    if not np.all(np.isfinite(J)) or not np.all(np.isfinite(r0)):
        # A failed simulation of the model, not a bug here: report it as a failed run.
        raise SimulationError("the residuals are not finite at or near the point analysed "
                              "(a simulation failed within a finite-difference step)")
    return J, r0


def analyse(residual: Residual, x: ArrayLike, lo: ArrayLike, hi: ArrayLike,
            names: Sequence[str] | None = None, *, method: str = "central",
            rel_step: float = 1e-3, rse_limit: float = 0.5, corr_limit: float = 0.95,
            rcond: float = 1e-8, s2: float | None = None,
            mapper: Mapper | None = None, sens_limit: float = 0.02) -> IdentifiabilityResult:
    """Identifiability of the parameters ``names`` of a fit whose residual vector is
    ``residual(x)``, at the optimum ``x`` within [lo, hi] (parameter units).

    ``rse_limit``: relative standard error above which a parameter is not identifiable
    (0.5 = 50 %); ``corr_limit``: |correlation| above which a pair is not separable;
    ``rcond``: relative singular-value threshold of the rank decision; ``s2``: residual
    variance to use instead of SSR/(m - n) (e.g. 1.0 when the residuals are already divided by
    their measurement standard deviations).  ``sens_limit``: a parameter whose relative
    sensitivity |dr/d ln x| is below this share of the strongest parameter's is only weakly
    identifiable: doubling it changes the fit less than a 2 % change of the strongest one, so
    its value rests on effects at the level of the noise and the simulation tolerance, and a
    standard error from the local Jacobian understates how far off it can be.  The other
    arguments go to :func:`fd_jacobian`.
    """
    x_a, lo_a, hi_a = _box(x, lo, hi)
    n = x_a.size
    names = [f"x{j}" for j in range(n)] if names is None else [str(s) for s in names]
    if len(names) != n:
        raise InputError(f"identifiability: {len(names)} names for {n} parameters")
    J, r0 = fd_jacobian(residual, x_a, lo_a, hi_a, method=method, rel_step=rel_step,
                        mapper=mapper)
    m = r0.size
    ssr = float(r0 @ r0)
    dof = m - n
    warnings: list[str] = []
    if s2 is None:
        s2 = ssr / dof if dof > 0 else float("nan")
        if dof <= 0:
            warnings.append(f"{m} residuals for {n} parameters leave no degrees of freedom: "
                            f"the residual variance, hence the standard errors, are unknown")
    scale = parameter_scale(x_a, lo_a, hi_a)
    Js = J * scale                                   # dimensionless parameters x/scale
    _, sv, Vt = np.linalg.svd(Js, full_matrices=False)
    sv_full = np.zeros(n)
    sv_full[:sv.size] = sv                           # m < n: the missing ones are zero
    V = np.zeros((n, n))
    V[:, :sv.size] = Vt.T
    if sv.size < n:                                  # complete the basis with the null space
        V[:, sv.size:] = np.linalg.svd(Vt, full_matrices=True)[2][sv.size:].T
    s_max = sv_full.max()
    floor = rcond * s_max if s_max > 0 else 1.0
    null = sv_full <= floor
    inv_s2 = 1.0 / np.maximum(sv_full, floor) ** 2
    cov_s = (V * inv_s2) @ V.T                       # (Js^T Js)^-1, singular part floored
    d = np.sqrt(np.diag(cov_s))
    correlation = np.clip(cov_s / np.outer(d, d), -1.0, 1.0)
    np.fill_diagonal(correlation, 1.0)
    # A parameter with a visible component along a lost direction is undetermined.
    lost = np.any(np.abs(V[:, null]) > np.sqrt(rcond), axis=1) if null.any() else \
        np.zeros(n, bool)
    covariance = s2 * cov_s * np.outer(scale, scale)
    covariance[lost, :] = np.inf
    covariance[:, lost] = np.inf
    stderr = np.where(lost, np.inf, np.sqrt(s2 * np.diag(cov_s)) * scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(stderr == 0, 0.0, stderr / np.abs(x_a))

    col = np.linalg.norm(Js, axis=0)
    col_max = col.max()
    rs = np.linalg.norm(J * x_a, axis=0)            # |dr/d ln x|
    for j, name in enumerate(names):
        if col[j] <= 1e-12 * col_max or col_max == 0:
            warnings.append(f"{name}: no effect on the residuals (Jacobian column ~ 0): "
                            f"not identifiable from these cases")
        elif lost[j]:
            warnings.append(f"{name}: undetermined (singular Fisher matrix): not identifiable "
                            f"from these cases")
        elif rel[j] > rse_limit:
            warnings.append(f"{name}: relative standard error {100 * rel[j]:.3g} % > "
                            f"{100 * rse_limit:.3g} %: not identifiable from these cases")
        elif rs[j] < sens_limit * rs.max():
            warnings.append(f"{name}: relative sensitivity {rs[j]:.3g} is "
                            f"{100 * rs[j] / rs.max():.2g} % of the strongest parameter's "
                            f"(< {100 * sens_limit:.3g} %): weakly identifiable, not "
                            f"determined by these cases beyond its order of magnitude")
    for i in range(n):
        for j in range(i + 1, n):
            if col[i] > 1e-12 * col_max and col[j] > 1e-12 * col_max \
                    and abs(correlation[i, j]) > corr_limit:
                warnings.append(f"{names[i]} and {names[j]}: correlation "
                                f"{correlation[i, j]:+.3f}: not separable from these cases "
                                f"(only a combination of them is determined)")
    return IdentifiabilityResult(
        names=names, x=x_a, residuals=r0, jacobian=J, sensitivity=J * x_a, fisher=J.T @ J,
        covariance=covariance, stderr=stderr, rel_stderr=rel, correlation=correlation,
        ssr=ssr, s2=float(s2), dof=dof, singular_values=sv_full, warnings=warnings)


def polish(residual: Residual, x0: ArrayLike, lo: ArrayLike, hi: ArrayLike,
           **kw: Any) -> tuple[np.ndarray, float, str]:
    """Local least-squares refinement of ``x0`` within [lo, hi]:
    ``scipy.optimize.least_squares(residual, x0, bounds=(lo, hi), method="trf", **kw)``.

    Returns ``(x, cost, message)`` with scipy's ``cost = 0.5 * sum(r**2)`` (half the EO
    fitness sum(r**2)) and scipy's termination message.  ``x0`` is clipped into the bounds
    first (an EO result lies on them at most; least_squares refuses points outside).
    """
    from scipy.optimize import least_squares   # local: importing mechanet.identify stays cheap

    lo_a = np.asarray(lo, dtype=float)
    hi_a = np.asarray(hi, dtype=float)
    x0_a = np.clip(np.asarray(x0, dtype=float), lo_a, hi_a)
    r0 = np.asarray(residual(x0_a), dtype=float)
    if not np.all(np.isfinite(r0)):
        # scipy would raise ValueError here (later non-finite points only shrink its step):
        # a candidate whose simulation fails at the start is a failed run, not a bug
        raise SimulationError("the residuals are not finite at the start of the "
                              "least-squares polish (a simulation failed or diverged there)")
    first = [x0_a.copy(), r0]

    def fun(x: np.ndarray) -> np.ndarray:
        if first and np.array_equal(x, first[0]):     # scipy's own first call: reuse it
            r = first[1]
            first.clear()
            return r
        return residual(x)
    res = least_squares(fun, x0_a, bounds=(lo_a, hi_a), method="trf", **kw)
    return res.x, float(res.cost), str(res.message)
