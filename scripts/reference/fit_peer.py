#!/usr/bin/python3
"""fit_peer.py: the peer fit of model-notes §5, an independent scipy
pipeline to compare pulsefit's fitter against: differential evolution, then
least_squares, on one beat of pressure.

Coordinates per term: a (flow amplitude, m/s: the peak of c u_A Psi_q on
the fitted grid, i.e. c rescaled), q, t_b (searched in log), u_b and
w = eps_b/(2 t_b) <= 40 rad/s; kappa and gamma follow from u_b and w
(Eqs. 24, 23, 58), the geometry (L, h, z, xi_m, R0, n, sigma0, t0) stays
fixed at the preset's values. Per site: u_c and t_s are searched; b1, b2,
b3 and P_ref enter linearly and are solved by linear least squares at each
evaluation (variable projection).

Input: CSV `time_s,pressure_mmHg` of one beat (foot to foot, t from 0);
it is resampled to --rate Hz (default 128) with a cubic spline.
Output: JSON (stdout or -o) with rmse_mmHg, evaluations, wall_time_s and
the fitted parameters keyed SECTION.NAME in SI; --ini-out writes a
parameter file that `pulsefit model` and pulse_model.py evaluate to the
fitted curve.

Usage: fit_peer.py BEAT.csv [--terms 1|3] [--params PRESET.ini] [--seed N]
                   [--maxiter N] [--rate HZ] [-o OUT.json] [--ini-out F.ini]
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np
from scipy import interpolate, optimize

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pulse_model as pm  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
PRESETS = {1: os.path.join(ROOT, "fits", "paper-aorta.ini"),
           3: os.path.join(ROOT, "fits", "paper-radial.ini")}

# Search box. Per site: u_c (m/s), t_s (s). Per term: a (m/s), q,
# log t_b (s), u_b (m/s), w (rad/s).
SITE_BOX = [(0.0, 10.0), (0.03, 1.0)]
TERM_BOX = [(-5.0, 5.0), (1.0, 16.0), (math.log(0.01), math.log(0.5)),
            (1.0, 30.0), (1.0, 40.0)]
PENALTY_MMHG = 1e3   # residual of an infeasible point, per sample


def read_beat(path):
    """Reads time_s,pressure_mmHg (header line; '#' lines skipped)."""
    rows = []
    with open(path, encoding="utf-8") as f:
        for ln, line in enumerate(f, 1):
            s = line.strip()
            if not s or s.startswith("#") or s.startswith("time_s"):
                continue
            a, b = s.split(",")[:2]
            rows.append((float(a), float(b)))
    d = np.array(rows)
    if d.shape[0] < 8:
        raise ValueError(f"{path}: too few samples")
    return d[:, 0] - d[0, 0], d[:, 1]


def resample(t, p, rate):
    """Cubic-spline resampling of a beat to rate Hz from t = 0 to t[-1]."""
    n = int(math.floor(t[-1] * rate + 1e-9)) + 1
    tn = np.arange(n) / rate
    if len(t) == n and np.allclose(t, tn, atol=1e-9):
        return tn, p.copy()
    return tn, interpolate.CubicSpline(t, p)(tn)


class Problem:
    """The fit objective on one beat, with the preset's fixed geometry."""

    def __init__(self, params, t, y):
        self.params = params
        self.site_name = next(iter(params["sites"]))
        self.site = params["sites"][self.site_name]
        self.terms = [tm for tm in params["terms"]
                      if tm["site"] == self.site_name]
        self.sol = params["solitary"]
        self.t, self.y = t, y
        self.rho = self.site["rho_b"]
        self.box = SITE_BOX + TERM_BOX * len(self.terms)
        self.nfev = 0

    def shapes(self, x, t):
        """Unit-peak flow shapes Psi_q/max|Psi_q| per term (on self.t) at
        times t, or None when infeasible. Also returns the normalisers."""
        u_c = x[0]
        out, norms = [], []
        for i, tm in enumerate(self.terms):
            a, q, ltb, u_b, w = x[2 + 5 * i: 7 + 5 * i]
            t_b = math.exp(ltb)
            eps = 2 * t_b * w
            k = u_c / u_b
            if not eps * eps + 1 - k * k > 0:      # kappa real (Eq. 24)
                return None, None
            with np.errstate(all="ignore"):
                big, _ = pm.term_shapes(q, self.t, tm["z"] / u_b, w, eps, k)
                norm = np.abs(big).max()
                if not (np.isfinite(norm) and norm > 0):
                    return None, None
                if t is not self.t:
                    big, _ = pm.term_shapes(q, t, tm["z"] / u_b, w, eps, k)
            if not np.all(np.isfinite(big)):
                return None, None
            out.append(big / norm)
            norms.append(norm)
        return out, norms

    def design(self, t, t_s):
        """Columns of the linear part: b1, b2, b3 (mmHg units) and P_ref."""
        e = np.exp(-t / t_s)
        t0 = self.sol["t0"]
        return np.column_stack([t / (t * t + t0 * t0), t * e, t * t * e,
                                np.ones_like(t)])

    def nonlinear_mmhg(self, x, t):
        """-P_b + P_c of Eq. (21) in mmHg at times t, or None."""
        sh, _ = self.shapes(x, t)
        if sh is None:
            return None
        u = np.zeros_like(t)
        for i, s in enumerate(sh):
            u += x[2 + 5 * i] * s
        return (-0.5 * self.rho * u * u + self.rho * x[0] * u) / pm.PA_PER_MMHG

    def residual(self, x):
        """Residuals (mmHg) at the samples, with the linear part projected
        out; a constant penalty where the point is infeasible."""
        self.nfev += 1
        g = self.nonlinear_mmhg(x, self.t)
        if g is None:
            return np.full_like(self.y, PENALTY_MMHG)
        A = self.design(self.t, x[1])
        beta, *_ = np.linalg.lstsq(A, self.y - g, rcond=None)
        return self.y - g - A @ beta

    def cost(self, x):
        r = self.residual(x)
        return float(r @ r)

    def linear(self, x):
        """(b1, b2, b3 in mmHg units, P_ref in mmHg) at x."""
        g = self.nonlinear_mmhg(x, self.t)
        beta, *_ = np.linalg.lstsq(self.design(self.t, x[1]), self.y - g,
                                   rcond=None)
        return beta


def fitted_params(prob, x):
    """The fitted point as a parameter set of pulse_model (SI), with kappa,
    gamma and c derived from (a, q, t_b, u_b, w)."""
    b1, b2, b3, p_ref = prob.linear(x)
    site = dict(prob.site, u_c=float(x[0]), P_ref=p_ref * pm.PA_PER_MMHG)
    sol = dict(prob.sol, b1=b1 * pm.PA_PER_MMHG, b2=b2 * pm.PA_PER_MMHG,
               b3=b3 * pm.PA_PER_MMHG, t_s=float(x[1]))
    _, norms = prob.shapes(x, prob.t)
    terms = []
    for i, tm in enumerate(prob.terms):
        a, q, ltb, u_b, w = (float(v) for v in x[2 + 5 * i: 7 + 5 * i])
        t_b = math.exp(ltb)
        eps, k = 2 * t_b * w, x[0] / u_b
        nt = dict(tm, q=q, t_b=t_b)
        # Eq. (58) with u_b^2 = mu_b/(rho t_b): gamma = h P_ref sigma0 /
        # (12 R0 rho u_b^2); Eq. (24): kappa = R0 sqrt(eps^2+1-k^2)/(2 u_b t_b).
        nt["gamma"] = tm["h"] * site["P_ref"] * tm["sigma0"] / (
            12 * tm["R0"] * site["rho_b"] * u_b * u_b)
        nt["kappa"] = tm["R0"] * math.sqrt(eps * eps + 1 - k * k) / (2 * u_b * t_b)
        nt["c"] = 1.0
        d = pm.derived(nt, site)
        nt["c"] = a / (d["u_A"] * norms[i])
        nt["_derived"] = {"u_b_m_s": u_b, "w_rad_s": w,
                          "front_s": tm["z"] / u_b, "amplitude_m_s": a}
        terms.append(nt)
    return {"sites": {prob.site_name: site}, "solitary": sol, "terms": terms,
            "free": {}}


def write_ini(fp, path):
    """Writes a fitted parameter set as an INI file in SI units."""
    (name, site), = fp["sites"].items()
    s = fp["solitary"]
    lines = ["; written by scripts/reference/fit_peer.py (peer fit), SI units",
             f"[site {name}]", f"rho_b = {site['rho_b']!r} kg/m^3",
             f"P_ref = {site['P_ref']!r} Pa", f"u_c   = {site['u_c']!r} m/s",
             "", "[solitary]", f"b1  = {s['b1']!r} Pa*s",
             f"b2  = {s['b2']!r} Pa/s", f"b3  = {s['b3']!r} Pa/s^2",
             f"t_s = {s['t_s']!r} s", f"t0  = {s['t0']!r} s"]
    for tm in fp["terms"]:
        lines += ["", f"[term {tm['name']}]", f"site   = {name}"]
        for key, (dim, _) in pm.TERM_KEYS.items():
            unit = {"time": " s", "length": " m"}.get(dim, "")
            val = int(tm[key]) if key == "n" else tm[key]
            lines.append(f"{key:<6} = {val!r}{unit}")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def report(prob, fp, x, beat, args, nfev_de, nfev_ls, wall, rmse_de):
    """The JSON report as a dict."""
    r = prob.residual(x)
    prob.nfev -= 1
    # Dense check: the fitted model (through c, kappa, gamma, i.e. the
    # forward model of pulse_model.py) on an 8x grid, against a cubic
    # spline of the fitted samples.
    td = np.linspace(0, prob.t[-1], 8 * (len(prob.t) - 1) + 1)
    _, cols = pm.evaluate(fp, td)
    spline = interpolate.CubicSpline(prob.t, prob.y)(td)
    _, cols_s = pm.evaluate(fp, prob.t)
    par = {}
    (name, site), = fp["sites"].items()
    for key in pm.SITE_KEYS:
        par[f"{name}.{key}"] = site[key]
    for key in pm.SOL_KEYS:
        par[f"solitary.{key}"] = fp["solitary"][key]
    der = {}
    for tm in fp["terms"]:
        for key in pm.TERM_KEYS:
            par[f"{tm['name']}.{key}"] = tm[key]
        for key, v in tm["_derived"].items():
            der[f"{tm['name']}.{key}"] = v
    return {
        "tool": "scripts/reference/fit_peer.py",
        "input": beat, "terms": len(prob.terms), "preset": args.params,
        "seed": args.seed, "maxiter": args.maxiter, "rate_hz": args.rate,
        "samples": len(prob.t),
        "rmse_mmHg": float(np.sqrt(np.mean(r * r))),
        "max_abs_residual_mmHg": float(np.abs(r).max()),
        "forward_model_rmse_mmHg": float(np.sqrt(np.mean(
            (cols_s["P_mmHg"] - prob.y) ** 2))),
        "dense_max_dev_mmHg": float(np.abs(cols["P_mmHg"] - spline).max()),
        "de_rmse_mmHg": rmse_de,
        "evaluations": nfev_de + nfev_ls,
        "evaluations_de": nfev_de, "evaluations_ls": nfev_ls,
        "wall_time_s": wall,
        "parameters": par, "derived": der,
    }


def fit(prob, seed, maxiter):
    """Differential evolution on the box, then least_squares from its best
    point. Returns (x, nfev_de, nfev_ls, rmse_de)."""
    lo = np.array([b[0] for b in prob.box])
    hi = np.array([b[1] for b in prob.box])
    de = optimize.differential_evolution(
        prob.cost, prob.box, seed=seed, maxiter=maxiter, popsize=15,
        tol=1e-3, mutation=(0.5, 1.0), recombination=0.7, polish=False,
        init="latinhypercube")
    nfev_de = prob.nfev
    rmse_de = math.sqrt(de.fun / len(prob.y))
    x0 = np.clip(de.x, lo, hi)
    ls = optimize.least_squares(prob.residual, x0, bounds=(lo, hi),
                                x_scale=(hi - lo) / 10, method="trf",
                                xtol=1e-8, ftol=1e-8, gtol=1e-8,
                                max_nfev=1000)
    return ls.x, nfev_de, prob.nfev - nfev_de, rmse_de


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("beat")
    ap.add_argument("--terms", type=int, choices=(1, 3), default=1)
    ap.add_argument("--params", default=None,
                    help="preset with the fixed geometry (default: "
                    "fits/paper-aorta.ini for 1 term, paper-radial for 3)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--maxiter", type=int, default=300,
                    help="differential-evolution generations (default 300)")
    ap.add_argument("--rate", type=float, default=128.0)
    ap.add_argument("-o", "--output", default=None)
    ap.add_argument("--ini-out", default=None)
    ap.add_argument("--resampled-out", default=None,
                    help="also write the resampled beat (the fitted data)")
    args = ap.parse_args(argv)
    args.params = args.params or PRESETS[args.terms]
    params = pm.read_params(args.params)
    site = next(iter(params["sites"]))
    n_site_terms = sum(tm["site"] == site for tm in params["terms"])
    if n_site_terms != args.terms:
        print(f"fit_peer.py: error: {args.params} has {n_site_terms} terms "
              f"at site {site}, --terms says {args.terms}", file=sys.stderr)
        return 2
    t, p = read_beat(args.beat)
    t, y = resample(t, p, args.rate)
    if args.resampled_out:
        with open(args.resampled_out, "w", encoding="utf-8") as f:
            f.write("time_s,pressure_mmHg\n")
            for a, b in zip(t, y):
                f.write(f"{a:.6f},{b:.6f}\n")
    prob = Problem(params, t, y)
    t0 = time.perf_counter()
    x, nfev_de, nfev_ls, rmse_de = fit(prob, args.seed, args.maxiter)
    wall = time.perf_counter() - t0
    fp = fitted_params(prob, x)
    rep = report(prob, fp, x, args.beat, args, nfev_de, nfev_ls, wall,
                 rmse_de)
    text = json.dumps(rep, indent=2) + "\n"
    if args.output:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    if args.ini_out:
        write_ini(fp, args.ini_out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
