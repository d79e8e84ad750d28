"""Template of the per-system integration kernels (appended to each generated kernel module,
where ``rhs``, ``jac`` and ``sw`` are defined).  numba-compatible Python: see kernels_common."""

TEMPLATE = r'''

# Newton stops when the weighted update is below this fraction of the error tolerance.
NEWTON_TOL = 0.1
# Backtracking on the residual norm (off: junction limiting does that job, as in SPICE).
LINE_SEARCH = False
# Refresh the Jacobian at every iteration.
FULL_NEWTON = False

@njit
def weights(x, scale, reltol, abstol, w):
    for i in range(x.shape[0]):
        a = abs(x[i])
        if scale[i] > a:
            a = scale[i]
        w[i] = 1.0 / (abstol + reltol * a)


@njit
def residual(x, a0, hist, t, u, p, s, sig, M, f, G):
    """G = M*(a0*x + hist) - f(x, t); returns |G|^2."""
    n = x.shape[0]
    f[:] = 0.0
    rhs(x, t, u, p, s, sig, f)
    v = np.empty(n)
    for i in range(n):
        v[i] = a0 * x[i] + hist[i]
    mdot(v, p, G)
    g2 = 0.0
    for i in range(n):
        G[i] -= f[i]
        g2 += G[i] * G[i]
    return g2


@njit
def limit_junctions(x, dx, lim):
    """SPICE's pnjlim on the update dx of each junction voltage: logarithmic damping above
    vcrit.  Returns True if any update was limited."""
    limited = False
    for k in range(lim.shape[0]):
        j = int(lim[k, 0])
        vt = lim[k, 1]
        vold = x[j]
        vnew = vold + dx[j]
        if vnew > lim[k, 2] and abs(vnew - vold) > 2.0 * vt:
            if vold > 0.0:
                arg = 1.0 + (vnew - vold) / vt
                if arg > 0.0:
                    vnew = vold + vt * math.log(arg)
                else:
                    vnew = lim[k, 2]
            else:
                vnew = vt * math.log(vnew / vt)
            dx[j] = vnew - vold
            limited = True
    return limited


@njit
def newton(x, hist, a0, t, u, p, s, sig, M, scale, reltol, abstol, f, J, w, lim, maxit,
           stats):
    """Newton on M*(a0*x + hist) = f(x, t); x is updated in place.  Returns True if converged.

    The Jacobian is factored on the first iteration and refreshed only when convergence is
    slow or the line search had to shorten the step (simplified Newton).  Backtracking on the
    residual norm keeps exponential junctions far from the solution from overshooting (SPICE
    limits junction voltages for the same reason)."""
    n = x.shape[0]
    G = np.empty(n)
    Gt = np.empty(n)
    A = np.empty((n, n))
    piv = np.zeros(n, dtype=np.int64)
    dx = np.empty(n)
    xt = np.empty(n)
    g0 = residual(x, a0, hist, t, u, p, s, sig, M, f, G)
    refresh = True
    conv_prev = 0.0
    for it in range(maxit):
        stats[2] += 1
        if refresh:
            J[:, :] = 0.0
            jac(x, t, u, p, s, sig, J)
            for i in range(n):
                for j in range(n):
                    A[i, j] = a0 * M[i, j] - J[i, j]
            if not lu_factor(A, piv):
                return False
            refresh = False
        for i in range(n):
            dx[i] = -G[i]
        lu_solve(A, piv, dx)
        for i in range(n):
            if not np.isfinite(dx[i]):
                return False
        limited = limit_junctions(x, dx, lim)
        fac = 1.0
        for i in range(n):
            xt[i] = x[i] + dx[i]
        weights(xt, scale, reltol, abstol, w)
        conv = 0.0
        for i in range(n):
            v = abs(dx[i]) * w[i]
            if v > conv:
                conv = v
        if conv < NEWTON_TOL and not limited:
            # converged: the update is far below the error tolerance (the residual may be at
            # round-off level, where a norm comparison means nothing)
            x[:] = xt
            return True
        g1 = residual(xt, a0, hist, t, u, p, s, sig, M, f, Gt)
        if LINE_SEARCH and not limited:
            for ls in range(12):
                if np.isfinite(g1) and (g1 <= g0 or g0 < 1e-300):
                    break
                fac *= 0.5
                for i in range(n):
                    xt[i] = x[i] + fac * dx[i]
                g1 = residual(xt, a0, hist, t, u, p, s, sig, M, f, Gt)
        if not np.isfinite(g1):
            return False
        x[:] = xt
        G[:] = Gt
        g0 = g1
        if not limited and fac == 1.0 and it > 0:
            # Residual test as SPICE's: every balance satisfied to abstol.  It converges steps
            # where the update is large only along a nearly singular direction (a node held
            # by nothing but blocking junctions), which the update test would never accept.
            gmax = 0.0
            for i in range(n):
                if abs(G[i]) > gmax:
                    gmax = abs(G[i])
            if gmax < abstol:
                return True
        conv *= fac
        if limited:
            refresh = True
            conv_prev = conv
            continue
        if FULL_NEWTON or fac < 1.0 or (it > 0 and conv > 0.3 * conv_prev):
            refresh = True
        conv_prev = conv
    return False


@njit
def margins(x, t, u, p, s, sig, sw_i, sw_diode, scale, vscale, abstol, swbuf, g):
    """Per switch: >= 0 while its mode is consistent (tolerances included)."""
    sw(x, t, u, p, swbuf)
    nsw = sw_i.shape[0]
    bad = 0
    for k in range(nsw):
        v = swbuf[k, 0]
        i = swbuf[k, 1]
        vf = swbuf[k, 2]
        fs = swbuf[k, 5]
        si = scale[sw_i[k]]
        if abs(x[sw_i[k]]) > si:
            si = abs(x[sw_i[k]])
        ti = 1e3 * abstol + 1e-7 * si
        tv = 1e3 * abstol + 1e-7 * vscale[k]
        if sw_diode[k]:
            if s[k] == 1.0:
                g[k] = i + ti
            else:
                g[k] = tv - (v - vf)
        else:
            if s[k] == 1.0:
                g[k] = fs + ti - abs(i)
            else:
                g[k] = v * sig[k] + tv
        if g[k] < 0.0:
            bad += 1
    return bad


@njit
def bdf_step(x, xp, xpp, hp, hpp, h, order, t, u, p, s, sig, M, scale, reltol, abstol, f, J,
             w, diff, xn, dxn, lim, stats):
    """One BDF step of size h from (t, x); xp, xpp are the two previous points, hp, hpp the
    steps that led to x and xp (0 when unknown).  Result in xn, its derivative estimate in dxn.
    Returns (ok, err) with err the weighted local-truncation-error estimate (<= 1 accepts).

    The error is estimated from the difference D between the corrector and the linear
    extrapolation of the last two points, scaled by a constant (for BDF2 this over-estimates
    the local error, by design: it keeps the global error near the tolerance, which the tests
    hold it to).  Newton starts from a quadratic extrapolation when three points are known."""
    n = x.shape[0]
    hist = np.empty(n)
    if order == 2:
        rho = h / hp
        a0 = (1 + 2 * rho) / ((1 + rho) * h)
        a1 = -(1 + rho) / h
        a2 = rho * rho / ((1 + rho) * h)
        for i in range(n):
            hist[i] = a1 * x[i] + a2 * xp[i]
        for i in range(n):
            xn[i] = x[i] + (x[i] - xp[i]) * (h / hp)
    else:
        a0 = 1.0 / h
        for i in range(n):
            hist[i] = -x[i] / h
            if hp > 0.0:
                xn[i] = x[i] + (x[i] - xp[i]) * (h / hp)
            else:
                xn[i] = x[i]
    if lim.shape[0] > 0:
        # the extrapolated junction voltages are limited like a Newton update
        step = xn - x
        limit_junctions(x, step, lim)
        for i in range(n):
            xn[i] = x[i] + step[i]
    pred = xn.copy()
    if order == 2 and hpp > 0.0:
        # Newton starts from the quadratic extrapolation through (t - hp - hpp, t - hp, t)
        s0 = -(hp + hpp)
        s1 = -hp
        l0 = (h - s1) * h / ((s0 - s1) * s0)
        l1 = (h - s0) * h / ((s1 - s0) * s1)
        l2 = (h - s0) * (h - s1) / (s0 * s1)
        for i in range(n):
            xn[i] = l0 * xpp[i] + l1 * xp[i] + l2 * x[i]
        if lim.shape[0] > 0:
            step = xn - x
            limit_junctions(x, step, lim)
            for i in range(n):
                xn[i] = x[i] + step[i]
    ok = newton(xn, hist, a0, t + h, u, p, s, sig, M, scale, reltol, abstol, f, J, w, lim, 10,
                stats)
    if not ok and hp > 0.0:
        # The extrapolated start can put an exponential junction far into forward bias, where
        # Newton creeps back one thermal voltage per iteration; restart from the last
        # accepted (consistent) state instead before giving up on this step size.
        xn[:] = x
        ok = newton(xn, hist, a0, t + h, u, p, s, sig, M, scale, reltol, abstol, f, J, w, lim,
                    10, stats)
    for i in range(n):
        dxn[i] = a0 * xn[i] + hist[i]
    if not ok:
        return False, 1e300
    if hp > 0.0:
        if order == 1:
            c = 0.5 * h / (h + hp)
        else:
            c = (h / (h + hp)) * (h / (2 * h + hp))
    else:
        c = 0.5
    err = 0.0
    for i in range(n):
        if diff[i]:
            a = abs(x[i])
            if abs(xn[i]) > a:
                a = abs(xn[i])
            if scale[i] > a:
                a = scale[i]
            d = xn[i] - pred[i] if hp > 0.0 else xn[i] - x[i]
            e = abs(d) * c / (abstol + reltol * a)
            if e > err:
                err = e
    return True, err


@njit
def advance(x, xp, state, t_end, p, s, sig, M, diff, scale, vscale, reltol, abstol,
            wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, bps, sw_i, sw_diode, lim,
            T, X, DX, stats):
    """Integrate from state (t, h, hp, order, hmax, hmin, htiny, nrec, bp_index) until t_end,
    an event or a full output buffer.  Returns a code: 0 reached t_end, 1 event (x is the state
    just past the crossing), 2 output buffer full, 3 step too small, 4 Newton failure, 5 time
    cannot advance (the step is below the float spacing of t: t + h == t)."""
    n = x.shape[0]
    t = state[0]
    h = state[1]
    hp = state[2]
    order = int(state[3])
    hmax = state[4]
    hmin = state[5]
    htiny = state[6]
    nrec = int(state[7])
    ib = int(state[8])
    hpp = 0.0          # the point before xp is not kept between calls
    xpp = np.zeros(n)
    nsw = sw_i.shape[0]
    ns = wk.shape[0]
    u = np.zeros(3 * ns)
    f = np.zeros(n)
    J = np.zeros((n, n))
    w = np.zeros(n)
    xn = np.zeros(n)
    dxn = np.zeros(n)
    xm = np.zeros(n)
    dxm = np.zeros(n)
    swbuf = np.zeros((max(nsw, 1), 6))
    g_lo = np.zeros(max(nsw, 1))
    g_hi = np.zeros(max(nsw, 1))
    code = 0
    nb = bps.shape[0]
    while t < t_end - hmin:
        if nrec >= T.shape[0] - 2:
            code = 2
            break
        while ib < nb and bps[ib] <= t + hmin:
            ib += 1
        if h > hmax:
            h = hmax
        if h > t_end - t:
            h = t_end - t
        hit_bp = False
        if ib < nb and t + h >= bps[ib] - hmin:
            h = bps[ib] - t
            hit_bp = True
        if t + h <= t:
            # h is below the float spacing of t: the loop would repeat this step forever
            code = 5
            break
        sources(t + h, wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, u)
        ok, err = bdf_step(x, xp, xpp, hp, hpp, h, order, t, u, p, s, sig, M, scale, reltol,
                           abstol, f, J, w, diff, xn, dxn, lim, stats)
        if (not ok) or err > 1.0:
            stats[1] += 1
            if not ok:
                h *= 0.25
            else:
                fac = 0.9 * err ** (-1.0 / (order + 1))
                if fac < 0.2:
                    fac = 0.2
                h *= fac
            if not ok:
                stats[3] += 1
            if h < hmin:
                code = 3 if ok else 4
                break
            continue
        if nsw > 0:
            bad = margins(xn, t + h, u, p, s, sig, sw_i, sw_diode, scale, vscale, abstol,
                          swbuf, g_hi)
            if bad > 0:
                # Locate the earliest crossing: secant/bisection on the step size.
                sources(t, wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, u)
                margins(x, t, u, p, s, sig, sw_i, sw_diode, scale, vscale, abstol, swbuf, g_lo)
                lo = 0.0
                hi = h
                tol = 1e-6 * h
                if tol < 4 * htiny:
                    tol = 4 * htiny
                for it in range(60):
                    if hi - lo <= tol:
                        break
                    cand = hi
                    for k in range(nsw):
                        if g_hi[k] < 0.0 and g_lo[k] > 0.0:
                            c = lo + (hi - lo) * g_lo[k] / (g_lo[k] - g_hi[k])
                            if c < cand:
                                cand = c
                    lim_lo = lo + 0.02 * (hi - lo)
                    lim_hi = hi - 0.02 * (hi - lo)
                    if cand < lim_lo:
                        cand = lim_lo
                    if cand > lim_hi:
                        cand = lim_hi
                    if it % 4 == 3:
                        cand = 0.5 * (lo + hi)
                    sources(t + cand, wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, u)
                    okm, errm = bdf_step(x, xp, xpp, hp, hpp, cand, order, t, u, p, s, sig,
                                         M, scale, reltol, abstol, f, J, w, diff, xm, dxm, lim,
                                         stats)
                    if not okm:
                        hi = cand
                        continue
                    badm = margins(xm, t + cand, u, p, s, sig, sw_i, sw_diode, scale, vscale,
                                   abstol, swbuf, g_hi)
                    if badm > 0:
                        hi = cand
                        xn[:] = xm
                        dxn[:] = dxm
                    else:
                        # consistent at cand: g_hi now holds its margins; restore the
                        # violated end's margins from the kept state xn.
                        lo = cand
                        g_lo[:] = g_hi
                        sources(t + hi, wk, wa, wt, wy, woff, wlen, wrep, wder, wscale, u)
                        margins(xn, t + hi, u, p, s, sig, sw_i, sw_diode, scale, vscale,
                                abstol, swbuf, g_hi)
                stats[0] += 1
                t = t + hi
                x[:] = xn
                T[nrec] = t
                X[nrec, :] = x
                DX[nrec, :] = dxn
                nrec += 1
                code = 1
                break
        stats[0] += 1
        xpp[:] = xp
        hpp = hp
        xp[:] = x
        hp = h
        x[:] = xn
        t = t + h
        for i in range(n):
            a = abs(x[i])
            if a > scale[i]:
                scale[i] = a
        T[nrec] = t
        X[nrec, :] = x
        DX[nrec, :] = dxn
        nrec += 1
        if hit_bp:
            order = 1
            hp = 0.0
            hpp = 0.0
        else:
            order = 2
        if err < 1e-12:
            fac = 2.0
        else:
            fac = 0.9 * err ** (-1.0 / (order + 1))
            if fac > 2.0:
                fac = 2.0
            if fac < 0.5:
                fac = 0.5
        h = h * fac
    state[0] = t
    state[1] = h
    state[2] = hp
    state[3] = order
    state[7] = nrec
    state[8] = ib
    return code
'''
