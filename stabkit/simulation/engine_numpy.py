"""The numpy reference engine of the simulator: all members at once, one sample after the other.

Takes a :class:`~stabkit.simulation.setup.SimSetup` and integrates the
sampled-data loop vectorised over the members (see
:mod:`stabkit.simulation.simulate` for the model): at each sample the encoder,
the velocity estimate, the environment, the control law
(:func:`stabkit.simulation.control_laws.control_step`), the delayed and held
actuator commands, the operator's feed-forward, the bookkeeping of the
summaries, events and series; between samples the exact sub-steps of
:func:`_substep` (Karnopp stick-slip where friction acts). It is the
reference that the numba kernels reproduce to the last bit, written with
array operations rather than loops so that it reads as the algorithm. It
also runs a :class:`~stabkit.models.environment.FunctionEnvironment`.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError, SimulationError
from ..models.codes import EnvKind, Why
from ..models.operator import ImpedanceOperator, TorqueOperator
from . import linear as L
from .control_laws import control_step, observe_np
from .result import LEDGER, SERIES, make_result

__all__ = ["run"]


class _Events:
    """Per-member event lists, recorded on changes of boolean flags."""

    def __init__(self, n, max_events):
        self.lists = [[] for _ in range(n)]
        self.prev = {}
        self.max = max_events

    def flag(self, t, key, on_name, off_name, cur, alive):
        prev = self.prev.get(key)
        self.prev[key] = cur
        if prev is None:
            idx = np.nonzero(cur & alive)[0]
            for i in idx:
                self._add(i, t, on_name)
            return
        ch = (cur != prev) & alive
        if ch.any():
            for i in np.nonzero(ch)[0]:
                self._add(i, t, on_name if cur[i] else off_name)

    def add(self, t, name, mask):
        for i in np.nonzero(mask)[0]:
            self._add(i, t, name)

    def _add(self, i, t, name):
        lst = self.lists[i]
        if len(lst) < self.max:
            lst.append((float(t), name))


class _Loop:
    """The state of all members and the phases of one sample, in the order :func:`run` calls them."""

    def __init__(self, s):
        self.s = s
        p, nb = s.p, s.nb
        self.z = np.zeros((nb, L.NZ))
        self.z[:, L.I_TH] = p["theta0"]
        self.z[:, L.I_OM] = p["omega0"]
        self.thq_prev = self.quant(self.z[:, L.I_TH])
        self.om_hat = np.zeros(nb)
        if s.ekind == EnvKind.LTI:
            num, den = s.lti
            x0 = self.thq_prev - p["theta_w"]
            self.xh = np.repeat(x0[:, None], den.shape[1], axis=1)  # x(k), x(k-1), ...
            dc_den = den.sum(axis=1)
            ok = np.abs(dc_den) > 1e-300
            dc = np.where(ok, num.sum(axis=1) / np.where(ok, dc_den, 1.0), 0.0)
            self.yh = np.repeat((dc * x0)[:, None], max(den.shape[1] - 1, 1), axis=1)
        self.kchoice = p["k1"].copy()
        self.env_state = s.environment.state0 if s.ekind == EnvKind.FUNCTION else None
        self.cst = {"E": np.zeros(nb), "tau_sb": np.zeros(nb), "tau_prev": np.zeros(nb), "tau_held": np.zeros(nb),
                    "q": s.q, "obs_um": np.zeros(nb), "obs_ub": np.zeros(nb)}
        self.buf_um = np.zeros((s.delay + 1, nb))
        self.buf_ub = np.zeros((s.delay + 1, nb))
        self.led = {k: np.zeros(nb) for k in LEDGER}
        self.KE0 = 0.5 * s.Jt * self.z[:, L.I_OM] ** 2
        self.led["KE"] = self.KE0.copy()
        self.rec = {k: np.empty((s.n_rec, nb)) for k in SERIES + LEDGER} if s.keep_series else None
        self.t_rec = np.empty(s.n_rec) if s.keep_series else None
        self.alive = np.ones(nb, dtype=bool)
        self.sm = dict(diverged_at=np.full(nb, np.inf), why=np.zeros(nb),
                       xpre=np.zeros(nb),  # max |theta - theta_w| up to the tail's first sample (runaway test)
                       wm_t=np.zeros(nb), wo_t=np.zeros(nb),  # W_motor, W_operator at the tail's first sample
                       min_W=np.zeros(nb), min_Em=np.zeros(nb), min_E=np.zeros(nb), max_pen=np.zeros(nb),
                       tail_lo=np.full(nb, np.inf), tail_hi=np.full(nb, -np.inf), led_err=np.zeros(nb))
        self.ev = _Events(nb, s.max_events) if s.events else None
        self.last_sign = np.zeros(nb)
        self.tail_start = int(0.75 * s.n_steps)
        self.Phi, self.W, self.Phis = s.Phi_u[s.inv], s.W_u[s.inv], s.Phis_u[s.inv]
        self.grid = np.arange(s.substeps + 1) * s.h
        # fractional delay: the brake limit applied before the switch (the zero command's at the start)
        self.Fb_held = np.maximum(0.0, p["residual"]) if s.has_brake else np.zeros(nb)
        self.ubm_held = np.zeros(nb)  # the brake magnitude (<= its tau_max) the observer saw held before t_f
        self.switch = None
        self.w_old = s.frac_step / s.substeps  # share of a sample the previous command holds

    def quant(self, th):
        """The encoder's reading: mid-tread rounding or truncation to the step q."""
        q = self.s.q
        if q == 0.0:
            return th.copy()
        if self.s.quantizer == "round":
            return q * np.floor(th / q + 0.5)
        return q * np.floor(th / q)

    def sense(self, k):
        """Position, its reading, the reading's increment and the velocity estimate at kT."""
        th = self.z[:, L.I_TH]
        thq = self.quant(th)
        dth = thq - self.thq_prev
        om_raw = dth / self.s.T
        a_f = self.s.a_f
        self.om_hat = a_f * self.om_hat + (1.0 - a_f) * om_raw if k > 0 else np.zeros(self.s.nb)
        if k == 0:
            dth = np.zeros(self.s.nb)
        self.thq_prev = thq
        return th, thq, dth, self.om_hat

    def environment(self, tk, thq, om_hat):
        """The reference torque tau_h(k) and the contact flag."""
        s, p, nb = self.s, self.s.p, self.s.nb
        if s.ekind == EnvKind.NONE:
            return np.zeros(nb), np.zeros(nb, dtype=bool)
        if s.ekind == EnvKind.LTI:
            num, den = s.lti
            x = thq - p["theta_w"]
            self.xh = np.roll(self.xh, 1, axis=1)
            self.xh[:, 0] = x
            y = np.sum(num * self.xh, axis=1)
            if den.shape[1] > 1:
                y = y - np.sum(den[:, 1:] * self.yh[:, :den.shape[1] - 1], axis=1)
            y = y / den[:, 0]
            if den.shape[1] > 1:
                self.yh = np.roll(self.yh, 1, axis=1)
                self.yh[:, 0] = y
            return -y, x > 0
        if s.ekind == EnvKind.FUNCTION:
            return self._function_environment(tk, thq, om_hat)
        x = thq - p["theta_w"]
        pen = s.side * x > 0
        if s.ekind == EnvKind.UNILATERAL:
            return np.where(pen, -p["K"] * x - p["B"] * om_hat, 0.0), pen
        sv = s.side * om_hat  # active spring: k1 compressing, k2 decompressing
        kchoice = np.where(sv > 0, p["k1"], np.where(sv < 0, p["k2"], self.kchoice))
        self.kchoice = np.where(pen, kchoice, p["k1"])
        return np.where(pen, -self.kchoice * x, 0.0), pen

    def _function_environment(self, tk, thq, om_hat):
        env, nb = self.s.environment, self.s.nb
        out = env.fn(thq, om_hat, self.env_state, tk)
        try:
            tau_h, self.env_state = out
        except (TypeError, ValueError):
            raise InputError("environment", "fn must return (tau_h, new_state)") from None
        tau_h = np.broadcast_to(np.asarray(tau_h, dtype=float), (nb,)).copy()
        if not np.all(np.isfinite(tau_h)):
            raise SimulationError("FunctionEnvironment returned a non-finite torque")
        return tau_h, (np.asarray(env.contact(thq), bool) if env.contact else tau_h != 0)

    def actuate(self, k, um, ub):
        """Commands delayed by d samples and held: motor command (saturated), brake friction limit Fb.

        Returns ``(Fb, Ff, um_h, ub_h)``: the brake limit and the friction
        applied from kT, and the motor command and brake magnitude held over
        the sample as the observers count them. With a fractional delay
        (``frac_step`` m > 0) the previous sample's commands hold until the
        sub-step m (:meth:`integrate` switches there, to ``self.switch``), and
        the held torques are the mix, a share ``w_old`` = m / N of the
        previous command and the rest of the new one. Sets ``tau_held``, the
        motor torque held over the sample, for the next sample's law.
        """
        s, p, d = self.s, self.s.p, self.s.delay
        slot = k % (d + 1)
        self.buf_um[slot] = um
        self.buf_ub[slot] = ub
        app = (k - d) % (d + 1)
        um_a, ub_a = self.buf_um[app], self.buf_ub[app]
        tcmd = np.clip(um_a, -p["tau_max"], p["tau_max"])
        Fb = np.maximum(np.minimum(ub_a, p["brake_tau_max"]), p["residual"]) if s.has_brake else np.zeros(s.nb)
        if s.frac_step == 0:
            self.z[:, L.I_TC] = tcmd
            self.z[:, L.I_TM] = np.where(s.a_m > 0, self.z[:, L.I_TM], tcmd)
            self.cst["tau_held"] = tcmd
            return Fb, Fb + p["coulomb"], um_a, ub_a
        w_old, w_new = self.w_old, 1.0 - self.w_old
        ubm = np.minimum(ub_a, p["brake_tau_max"])
        um_h = w_old * self.z[:, L.I_TC] + w_new * tcmd
        ub_h = w_old * self.ubm_held + w_new * ubm
        self.ubm_held = ubm
        self.cst["tau_held"] = um_h
        self.switch = (tcmd, Fb, Fb + p["coulomb"])
        Fb_old, self.Fb_held = self.Fb_held, Fb
        return Fb_old, Fb_old + p["coulomb"], um_h, ub_h

    def operator_inputs(self, tk, th):
        """The operator's feed-forward f, f1 on the sub-step grid, its torque tau_z at kT (sets U_operator)."""
        s, op, nb, N, h = self.s, self.s.operator, self.s.nb, self.s.substeps, self.s.h
        kh, bh = s.p["k_h"], s.p["b_h"]
        tg = tk + self.grid
        if isinstance(op, ImpedanceOperator):
            # theta_d is followed as the piecewise-linear interpolant of its values on the
            # sub-step grid (first-order hold), omega_d = its slope: exact for such inputs.
            thd, _ = op.trajectory(tg)
            sl = np.diff(thd) / h
            f0 = kh[:, None] * thd[None, :-1] + bh[:, None] * sl[None, :]
            f1 = kh[:, None] * sl[None, :]
            U = 0.5 * kh * (thd[0] - th) ** 2
            tau_z = f0[:, 0] - kh * th - bh * self.z[:, L.I_OM]
        elif isinstance(op, TorqueOperator):
            if op.hold == "zoh":
                f0 = np.broadcast_to(op(np.array([tk]))[0], (nb, N))
                f1 = np.zeros((nb, N))
            else:
                tq = op(tg)
                f0 = np.broadcast_to(tq[None, :-1], (nb, N))
                f1 = np.broadcast_to((np.diff(tq) / h)[None, :], (nb, N))
            U = np.zeros(nb)
            tau_z = f0[:, 0].copy()
        else:
            f0 = np.zeros((nb, N))
            f1 = f0
            U = np.zeros(nb)
            tau_z = np.zeros(nb)
        self.led["U_operator"] = U
        return f0, f1, tau_z

    def bookkeep(self, k, th):
        """Ledger residual, running minima, penetration, the tail's range and the runaway test's values."""
        led, sm, s = self.led, self.sm, self.s
        resid = led["KE"] - self.KE0 - (led["W_operator"] + led["W_motor"] - led["D_brake"]
                                        - led["D_viscous"] - led["D_coulomb"])
        sm["led_err"] = np.maximum(sm["led_err"], np.abs(resid))
        sm["min_W"] = np.minimum(sm["min_W"], led["W_operator"])
        sm["min_Em"] = np.minimum(sm["min_Em"], -led["W_motor"])
        sm["min_E"] = np.minimum(sm["min_E"], self.cst["E"])
        pen_now = s.side * (th - s.p["theta_w"]) if s.ekind != EnvKind.NONE else np.zeros(s.nb)
        sm["max_pen"] = np.maximum(sm["max_pen"], pen_now)
        if k >= self.tail_start:
            sm["tail_lo"] = np.minimum(sm["tail_lo"], th)
            sm["tail_hi"] = np.maximum(sm["tail_hi"], th)
        if k <= self.tail_start:
            sm["xpre"] = np.maximum(sm["xpre"], np.abs(th - s.p["theta_w"]))
            if k == self.tail_start:
                sm["wm_t"] = led["W_motor"].copy()
                sm["wo_t"] = led["W_operator"].copy()

    def log_events(self, tk, contact, um, ub, P, om_hat):
        """Flag changes of contact, motor saturation, brake, observer sign, power sign; reversals."""
        ev, alive, tmax = self.ev, self.alive, self.s.p["tau_max"]
        ev.flag(tk, "contact", "contact", "release", contact, alive)
        ev.flag(tk, "msat", "motor_saturated", "motor_unsaturated",
                (np.abs(um) >= tmax * (1 - 1e-12)) & (tmax > 0) & (um != 0), alive)
        ev.flag(tk, "brake", "brake_on", "brake_off", ub > 1e-12, alive)
        ev.flag(tk, "E", "observer_negative", "observer_nonnegative", self.cst["E"] < 0, alive)
        ev.flag(tk, "P", "power_negative", "power_nonnegative", P < 0, alive)
        sg = np.sign(om_hat)
        rev = (sg != 0) & (self.last_sign != 0) & (sg != self.last_sign) & alive
        if rev.any():
            ev.add(tk, "reversal", rev)
        self.last_sign = np.where(sg != 0, sg, self.last_sign)

    def record(self, k, tk, vals):
        r = k // self.s.record_every
        self.t_rec[r] = tk
        vals.update(omega=self.z[:, L.I_OM], tau_m=self.z[:, L.I_TM], E=self.cst["E"])
        for name in SERIES:
            self.rec[name][r] = vals[name]
        for name in LEDGER:
            self.rec[name][r] = self.led[name]

    def integrate(self, f0, f1, Ff, Fb):
        """One sample of sub-steps; the ledger accrues each sub-step's exact integrals.

        With a fractional delay the new commands (``self.switch``) take over
        at the start of sub-step ``frac_step``: the stick-slip test and the
        friction work of every later sub-step see them.
        """
        s, led, p = self.s, self.led, self.s.p
        kh, bh = p["k_h"], p["b_h"]
        z = self.z
        for i in range(s.substeps):
            if i == s.frac_step and i > 0:
                tcmd, Fb, Ff = self.switch
                z[:, L.I_TC] = tcmd
                z[:, L.I_TM] = np.where(s.a_m > 0, z[:, L.I_TM], tcmd)
            z[:, L.I_F] = f0[:, i]
            z[:, L.I_F1] = f1[:, i]
            zn, qi, absd = _substep(z, self.Phi, self.W, self.Phis, s.M, s.Ms, kh, Ff, s.h)
            th0 = z[:, L.I_TH]
            th1 = zn[:, L.I_TH]
            led["W_motor"] += qi[:, 1]
            led["D_viscous"] += p["b"] * qi[:, 0]
            led["D_brake"] += p["viscous"] * qi[:, 0] + Fb * absd
            led["D_coulomb"] += p["coulomb"] * absd
            led["W_operator"] += qi[:, 2] - 0.5 * kh * (th1 * th1 - th0 * th0) - bh * qi[:, 0]
            z = zn
        self.z = z
        led["KE"] = 0.5 * s.Jt * z[:, L.I_OM] ** 2

    def diverge(self, k, tau_h, z_old, led_old):
        """Members that left the limits or went non-finite in this sample: flagged, frozen at z_old."""
        s, z, led, sm = self.s, self.z, self.led, self.sm
        env_bad = ~(np.abs(tau_h) < np.inf)  # the environment's own state overflowed (e.g. an unstable H)
        nonfinite = ~np.all(np.isfinite(z), axis=1) | ~np.isfinite(led["KE"])
        nonfinite |= ~np.isfinite(led["W_operator"] + led["W_motor"] + led["D_brake"] + led["D_viscous"]
                                  + led["D_coulomb"])
        limit = (np.abs(z[:, L.I_TH]) > s.theta_limit) | (np.abs(z[:, L.I_OM]) > s.omega_limit)
        code_now = np.where(env_bad, Why.ENV, np.where(nonfinite, Why.NONFINITE, np.where(limit, Why.LIMIT, 0)))
        newly = (code_now > 0) & self.alive
        if newly.any():
            sm["why"][newly] = code_now[newly]
            sm["diverged_at"][newly] = (k + 1) * s.T
            self.alive &= ~newly
            if self.ev is not None:
                self.ev.add((k + 1) * s.T, "diverged", newly)
        if not self.alive.all():
            dead = ~self.alive
            z[dead] = z_old[dead]
            for kk in led:
                led[kk][dead] = led_old[kk][dead]

    def result(self):
        s, series, ledger = self.s, None, None
        if s.keep_series:
            series = {k: self.rec[k].T for k in SERIES}
            ledger = {k: self.rec[k].T for k in LEDGER}
        return make_result(s, self.t_rec, series, ledger, dict(self.sm, alive=self.alive, KE0=self.KE0),
                           self.led, self.ev.lists if self.ev is not None else None)


def run(s):
    """Simulate the run described by ``s`` (a :class:`~stabkit.simulation.setup.SimSetup`).

    Parameters
    ----------
    s : SimSetup
        The validated, discretised run (:func:`stabkit.simulation.setup.build_setup`).

    Returns
    -------
    SimResult
    """
    r = _Loop(s)
    for k in range(s.n_steps + 1):
        tk = k * s.T
        th, thq, dth, om_hat = r.sense(k)
        tau_h, contact = r.environment(tk, thq, om_hat)
        um, ub, S, alpha = control_step(s.code, tau_h, om_hat, dth, s.T, r.cst, s.p)
        P = -tau_h * om_hat
        Fb, Ff, um_h, ub_h = r.actuate(k, um, ub)
        observe_np(s.code, s.observer, r.cst, tau_h, om_hat, dth, um_h, ub_h, s.T, s.p)
        f0, f1, tau_z = r.operator_inputs(tk, th)
        r.bookkeep(k, th)
        if r.ev is not None:
            r.log_events(tk, contact, um, ub, P, om_hat)
        if s.keep_series and k % s.record_every == 0:
            r.record(k, tk, dict(theta=th, theta_q=thq, omega_hat=om_hat, tau_h=tau_h, tau_b=Fb, tau_z=tau_z,
                                 S=S, alpha=alpha, P=P))
        if k == s.n_steps:
            break
        z_old = r.z.copy()
        led_old = {kk: v.copy() for kk, v in r.led.items()}
        r.integrate(f0, f1, Ff, Fb)
        r.diverge(k, tau_h, z_old, led_old)
    return r.result()


def _substep(z, Phi, W, Phis, M, Ms, kh, Ff, h):
    """One sub-step for all members: sliding (exact), sticking, or crossing.

    Returns the new state, the ledger quadratic integrals (n, 3) and the
    total |dtheta| travelled while sliding (for the friction work).
    """
    om = z[:, L.I_OM]
    fr = Ff > 0
    at_rest = fr & (om == 0)
    tnet = z[:, L.I_TM] + z[:, L.I_F] - kh * z[:, L.I_TH]
    stuck = at_rest & (np.abs(tnet) <= Ff)
    s = np.where(at_rest, np.sign(tnet), np.sign(om))
    s = np.where(stuck | ~fr, 0.0, s)
    z = z.copy()
    z[:, L.I_FR] = -s * Ff
    zn = np.einsum("nij,nj->ni", Phi, z)
    qi = np.einsum("nkij,ni,nj->nk", W, z, z)
    if stuck.any():
        zn[stuck] = np.einsum("nij,nj->ni", Phis[stuck], z[stuck])
        zn[stuck, L.I_TH] = z[stuck, L.I_TH]
        zn[stuck, L.I_OM] = 0.0
        qi[stuck] = 0.0
    absd = np.abs(zn[:, L.I_TH] - z[:, L.I_TH])
    cross = fr & ~stuck & (s * zn[:, L.I_OM] < 0)
    if cross.any():
        idx = np.nonzero(cross)[0]
        zc, qc, ac = _resolve_crossings(z[idx], M[idx], Ms[idx], kh[idx], Ff[idx], s[idx], h)
        zn[idx] = zc
        qi[idx] = qc
        absd[idx] = ac
    return zn, qi, absd


def _resolve_crossings(z, M, Ms, kh, Ff, s, h):
    """Members whose velocity crosses zero inside the sub-step (Karnopp stick-slip)."""
    n = z.shape[0]
    q = np.zeros((n, 3))
    absd = np.zeros(n)
    rem = np.full(n, h)
    zc = z.copy()
    sign = s.copy()
    active = np.ones(n, dtype=bool)  # still sliding with a pending crossing
    for _ in range(4):
        ia = np.nonzero(active)[0]
        if ia.size == 0:
            break
        v = L.taylor_coeffs(M[ia], zc[ia])
        # does it cross within rem?
        zend = L.taylor_eval(v, rem[ia])
        crosses = sign[ia] * zend[:, L.I_OM] <= 0
        # members that do not cross (after a restart) finish sliding
        nc = ia[~crosses]
        if nc.size:
            vv = v[~crosses]
            q[nc] += L.taylor_integrals(vv, rem[nc])
            absd[nc] += np.abs(zend[~crosses, L.I_TH] - zc[nc, L.I_TH])
            zc[nc] = zend[~crosses]
            active[nc] = False
            rem[nc] = 0.0
        ic = ia[crosses]
        if ic.size == 0:
            break
        vc = v[crosses]
        tstar = L.taylor_omega_root(vc, rem[ic], sign[ic])
        zt = L.taylor_eval(vc, tstar)
        q[ic] += L.taylor_integrals(vc, tstar)
        absd[ic] += np.abs(zt[:, L.I_TH] - zc[ic, L.I_TH])
        zt[:, L.I_OM] = 0.0
        rem[ic] = rem[ic] - tstar
        zc[ic] = zt
        # at rest: stick or slide the other way (Karnopp)
        tnet = zt[:, L.I_TM] + zt[:, L.I_F] - kh[ic] * zt[:, L.I_TH]
        st = np.abs(tnet) <= Ff[ic]
        isk = ic[st]
        if isk.size:
            _stick(zc, isk, Ms, rem)
            active[isk] = False
        isl = ic[~st]
        sign[isl] = np.sign(tnet[~st])
        zc[isl, L.I_FR] = -sign[isl] * Ff[isl]
    left = np.nonzero(active & (rem > 0))[0]
    if left.size:  # more than 4 reversals in one sub-step: hold (documented limit)
        zc[left, L.I_OM] = 0.0
        _stick(zc, left, Ms, rem)
    return zc, q, absd


def _stick(zc, idx, Ms, rem):
    """Shaft held for the remaining time: only current loop and feed-forward evolve."""
    v = L.taylor_coeffs(Ms[idx], zc[idx])
    ze = L.taylor_eval(v, rem[idx])
    ze[:, L.I_TH] = zc[idx, L.I_TH]
    ze[:, L.I_OM] = 0.0
    zc[idx] = ze
    rem[idx] = 0.0
