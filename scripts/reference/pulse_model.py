#!/usr/bin/python3
"""pulse_model.py: an independent numpy/scipy reference of the forward model
of ../shared/docs/paper.md (Eqs. 21-38, 57-61), written from the paper and
../shared/docs/model-notes.md only (not from src/*.c). It reads the same INI
parameter files as `pulsefit model` and prints the same CSV columns:

  t_s,P_mmHg,Ps_mmHg,Pb_mmHg,Pc_mmHg,u_m_s,u_<TERM>_m_s...,R_m,tau_s_Pa

Usage: pulse_model.py PARAMS.ini [--site NAME] [--dt S] [--t-end S]

Everything inside is SI; pressures are converted to mmHg only on output.
"""
import argparse
import configparser
import math
import sys

import numpy as np
from scipy import special

PA_PER_MMHG = 133.322387415  # conventional millimetre of mercury

# Accepted units: name -> (dimension, SI value of one unit).
UNITS = {
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3),
    "s": ("time", 1.0), "ms": ("time", 1e-3),
    "Pa": ("pressure", 1.0), "kPa": ("pressure", 1e3),
    "mmHg": ("pressure", PA_PER_MMHG),
    "m/s": ("velocity", 1.0), "cm/s": ("velocity", 1e-2),
    "mm/s": ("velocity", 1e-3),
    "kg/m^3": ("density", 1.0), "g/cm^3": ("density", 1e3),
    "Pa*s": ("p_time", 1.0), "mmHg*s": ("p_time", PA_PER_MMHG),
    "Pa/s": ("p_rate", 1.0), "mmHg/s": ("p_rate", PA_PER_MMHG),
    "Pa/s^2": ("p_rate2", 1.0), "mmHg/s^2": ("p_rate2", PA_PER_MMHG),
}

# Keys of each section: name -> (dimension, SI value of a bare number).
SITE_KEYS = {"rho_b": ("density", 1.0), "P_ref": ("pressure", 1.0),
             "u_c": ("velocity", 1.0)}
SOL_KEYS = {"b1": ("p_time", PA_PER_MMHG), "b2": ("p_rate", PA_PER_MMHG),
            "b3": ("p_rate2", PA_PER_MMHG), "t_s": ("time", 1.0),
            "t0": ("time", 1.0)}
TERM_KEYS = {"q": ("none", 1.0), "c": ("none", 1.0), "kappa": ("none", 1.0),
             "n": ("none", 1.0), "sigma0": ("none", 1.0),
             "gamma": ("none", 1.0), "t0": ("time", 1.0),
             "t_b": ("time", 1.0), "L": ("length", 1.0),
             "h": ("length", 1.0), "z": ("length", 1.0),
             "xi_m": ("length", 1.0), "R0": ("length", 1.0)}


class ParamError(Exception):
    """A parameter file that cannot be used; the message names file and key."""


def parse_value(text, dim, bare_si, where):
    """Parses 'NUMBER [UNIT] [fit LO HI]' into (value_si, (lo_si, hi_si) or
    None). dim is the key's dimension, bare_si the SI value of a bare 1."""
    tok = text.split()
    if not tok:
        raise ParamError(f"{where}: empty value")
    fit = None
    if "fit" in tok:
        i = tok.index("fit")
        if len(tok) != i + 3:
            raise ParamError(f"{where}: 'fit' needs LO HI")
        fit = (float(tok[i + 1]), float(tok[i + 2]))
        tok = tok[:i]
    if len(tok) not in (1, 2):
        raise ParamError(f"{where}: cannot read '{text}'")
    x = float(tok[0])
    scale = bare_si
    if len(tok) == 2:
        unit = UNITS.get(tok[1])
        if unit is None or unit[0] != dim:
            raise ParamError(f"{where}: unit '{tok[1]}' is not a {dim} unit")
        scale = unit[1]
    if fit is not None:
        fit = (fit[0] * scale, fit[1] * scale)
    return x * scale, fit


def read_params(path):
    """Reads an INI parameter file. Returns a dict with 'sites' (name ->
    values), 'solitary' (values), 'terms' (list of dicts with 'name', 'site'
    and values), all SI, and 'free' (SECTION.NAME -> (lo, hi), SI)."""
    cp = configparser.ConfigParser(inline_comment_prefixes=(";", "#"),
                                   comment_prefixes=(";", "#"),
                                   interpolation=None, strict=True)
    cp.optionxform = str
    with open(path, encoding="utf-8") as f:
        cp.read_file(f)
    out = {"sites": {}, "solitary": None, "terms": [], "free": {}}

    def values(sec, keys, label, skip=()):
        d = {}
        for key, text in cp.items(sec):
            if key in skip:
                continue
            if key not in keys:
                raise ParamError(f"{path}: [{sec}]: unknown key '{key}'")
            dim, bare = keys[key]
            d[key], fit = parse_value(text, dim, bare, f"{path}: [{sec}] {key}")
            if fit is not None:
                out["free"][f"{label}.{key}"] = fit
        missing = [k for k in keys if k not in d]
        if missing:
            raise ParamError(f"{path}: [{sec}]: missing {', '.join(missing)}")
        return d

    for sec in cp.sections():
        kind, _, name = sec.partition(" ")
        name = name.strip()
        if kind == "site":
            out["sites"][name] = values(sec, SITE_KEYS, name)
        elif kind == "solitary":
            out["solitary"] = values(sec, SOL_KEYS, "solitary")
        elif kind == "term":
            d = values(sec, TERM_KEYS, name, skip=("site",))
            d["name"] = name
            d["site"] = cp.get(sec, "site", fallback=None)
            out["terms"].append(d)
        else:
            raise ParamError(f"{path}: unknown section [{sec}]")
    if not out["sites"] or out["solitary"] is None or not out["terms"]:
        raise ParamError(f"{path}: needs a [site], [solitary] and a [term]")
    for t in out["terms"]:
        if t["site"] is None:
            if len(out["sites"]) != 1:
                raise ParamError(f"{path}: [term {t['name']}] needs site =")
            t["site"] = next(iter(out["sites"]))
        elif t["site"] not in out["sites"]:
            raise ParamError(f"{path}: [term {t['name']}]: no site {t['site']}")
    return out


def solitary_pa(sol, t):
    """P_s(t) of Eq. (59), Pa: b1 t/(t^2+t0^2) + (b2 t + b3 t^2) e^(-t/t_s)."""
    return (sol["b1"] * t / (t * t + sol["t0"] ** 2)
            + (sol["b2"] * t + sol["b3"] * t * t) * np.exp(-t / sol["t_s"]))


def derived(term, site):
    """Derived quantities of one term (Eqs. 22-24, 35-38, 58), SI. Raises
    ParamError when eps_b^2 <= 0 (Eq. 24 needs eps_b > 0)."""
    rho, p_ref, u_c = site["rho_b"], site["P_ref"], site["u_c"]
    t_b, t0, L, R0 = term["t_b"], term["t0"], term["L"], term["R0"]
    kappa, n = term["kappa"], term["n"]
    mu_b = term["h"] * p_ref * term["sigma0"] * t_b / (12 * R0 * term["gamma"])
    u_b = math.sqrt(mu_b / (rho * t_b))                  # Eq. (23)
    u0 = L / t0                                          # Eq. (23)
    de_b, U_b, U_c = t_b / t0, u_b / u0, u_c / u0        # Eq. (22)
    k = U_c / U_b
    beta = L / R0
    zeta = kappa * beta                                  # Eq. (26)
    eps2 = 4 * U_b ** 2 * de_b ** 2 * zeta ** 2 + k ** 2 - 1   # Eq. (24)
    if not eps2 > 0:
        raise ParamError(f"term {term['name']}: eps_b^2 = {eps2:g} <= 0; "
                         "Eq. (24) needs eps_b > 0")
    eps = math.sqrt(eps2)
    u_ref = p_ref * R0 / mu_b                            # Eq. (36)
    ra = 1 + term["xi_m"] / R0                           # Eq. (54)
    x = kappa * ra
    c_r = u_ref * ra ** n / (u0 * kappa ** 2)            # Eq. (35)
    j0a, j1a = special.j0(x), special.j1(x)
    alpha_a = c_r * ((n + 1) / x * j1a / j0a - 1)        # Eq. (35) at r_a
    u_A = u0 * beta * alpha_a / ra                       # Eq. (38)
    # d alpha_z / d r~ of Eq. (37) at r~_a.
    dalz_a = (n + 1) * c_r / ra * (-kappa * j1a / j0a - (n - 1) / ra)
    return {"mu_b": mu_b, "u_b": u_b, "u0": u0, "k": k, "eps": eps,
            "u_ref": u_ref, "ra": ra, "alpha_a": alpha_a, "u_A": u_A,
            "dalz_a": dalz_a, "rate": eps / (2 * t_b)}


def psi_triplet(q, t, z_over_ub, rate, eps, k):
    """psi_{q-1}, psi_q, psi_{q+1} of Eq. (29) at times t (array, s), with
    tau_b = rate t and eta_b = rate z/u_b (Eq. 24, rate = eps_b/(2 t_b)).
    Zero where tau_b <= eta_b (before the front)."""
    t = np.asarray(t, dtype=float)
    dt_front = t - z_over_ub
    on = dt_front > 0
    tm = rate * dt_front[on]                # tau - eta
    tp = rate * (t[on] + z_over_ub)         # tau + eta
    eta = rate * z_over_ub
    tau = rate * t[on]
    s = np.sqrt(tm * tp)
    ratio = tm / tp
    env = np.exp((k * eta - tau) / eps)
    out = []
    for nu in (q - 1, q, q + 1):
        v = np.zeros_like(t)
        v[on] = env * ratio ** (nu / 2) * special.jv(nu, s)
        out.append(v)
    return out


def term_shapes(q, t, z_over_ub, rate, eps, k):
    """(Psi_q, -dpsi_q/deta_b) of Eqs. (30) and (31) at times t."""
    pm, p0, pp = psi_triplet(q, t, z_over_ub, rate, eps, k)
    big_psi = 0.5 * (pm - pp - 2 / eps * p0)           # Eq. (30)
    m_deta = 0.5 * (pm + pp - 2 * k / eps * p0)        # Eq. (31)
    return big_psi, m_deta


def evaluate(params, t, site_name=None):
    """Evaluates the model at times t (s) for one site. Returns (columns,
    names): an ordered list of CSV column names and a dict of arrays."""
    sites = params["sites"]
    if site_name is None:
        if len(sites) != 1:
            raise ParamError("several sites: give --site")
        site_name = next(iter(sites))
    site = sites[site_name]
    terms = [tm for tm in params["terms"] if tm["site"] == site_name]
    t = np.asarray(t, dtype=float)
    rho, u_c = site["rho_b"], site["u_c"]
    u = np.zeros_like(t)
    xi = np.zeros_like(t)
    tau_s = np.zeros_like(t)
    cols = {}
    names = []
    for tm in terms:
        d = derived(tm, site)
        big_psi, m_deta = term_shapes(tm["q"], t, tm["z"] / d["u_b"],
                                      d["rate"], d["eps"], d["k"])
        u_i = tm["c"] * d["u_A"] * big_psi                           # Eq. (38)
        u += u_i                                                     # Eq. (60)
        xi += tm["L"] * d["alpha_a"] * (d["u0"] / d["u_b"]) * tm["c"] * m_deta
        tau_s += d["mu_b"] * d["u0"] / tm["R0"] * d["dalz_a"] * tm["c"] * big_psi
        cols[f"u_{tm['name']}_m_s"] = u_i
        names.append(f"u_{tm['name']}_m_s")
    ps = solitary_pa(params["solitary"], t)
    pb = 0.5 * rho * u * u                                           # Eq. (21)
    pc = rho * u_c * u
    p = ps - pb + pc + site["P_ref"]
    out = {"t_s": t, "P_mmHg": p / PA_PER_MMHG, "Ps_mmHg": ps / PA_PER_MMHG,
           "Pb_mmHg": pb / PA_PER_MMHG, "Pc_mmHg": pc / PA_PER_MMHG,
           "u_m_s": u}
    out.update(cols)
    out["R_m"] = terms[0]["R0"] + xi                                 # Eq. (57)
    out["tau_s_Pa"] = tau_s                                          # Eq. (61)
    order = ["t_s", "P_mmHg", "Ps_mmHg", "Pb_mmHg", "Pc_mmHg", "u_m_s"] \
        + names + ["R_m", "tau_s_Pa"]
    return order, out


def time_grid(dt, t_end):
    """t = 0, dt, 2 dt, ... up to t_end (inclusive within rounding)."""
    n = int(math.floor(t_end / dt + 1e-9))
    return np.arange(n + 1) * dt


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("params")
    ap.add_argument("--site", default=None)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--t-end", type=float, default=1.0)
    a = ap.parse_args(argv)
    try:
        params = read_params(a.params)
        order, cols = evaluate(params, time_grid(a.dt, a.t_end), a.site)
    except (ParamError, ValueError, OSError, configparser.Error) as e:
        print(f"pulse_model.py: error: {e}", file=sys.stderr)
        return 3
    w = sys.stdout.write
    w(",".join(order) + "\n")
    data = np.column_stack([cols[c] for c in order])
    for row in data:
        w(",".join(f"{x:.17g}" for x in row) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
