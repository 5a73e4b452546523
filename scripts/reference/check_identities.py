#!/usr/bin/python3
"""check_identities.py: checks the reference eigenfunctions of pulse_model.py
against the paper's identities by central finite differences: Eq. (30)
(Psi_q = dpsi_q/dtau_b), Eq. (31) (-dpsi_q/deta_b), and the Klein-Gordon
equation (27) for Phi = e^((tau - k eta)/eps) psi_q. Also alpha_z(r_a) = 0
and alpha_z = alpha' + alpha/r (model-notes §6). Prints the worst relative
deviations; exit 1 if any exceeds 1e-6."""
import sys

import numpy as np
from scipy import special

import pulse_model as pm


def psi(q, tau, eta, eps, k):
    """psi_q(tau, eta) of Eq. (29) through pulse_model.psi_triplet."""
    # psi_triplet takes t, z/u_b and rate with tau = rate t, eta = rate z/u_b.
    return pm.psi_triplet(q, np.atleast_1d(tau), eta, 1.0, eps, k)[1]


def main():
    worst = 0.0
    for q, eps, k in [(4, 6.0, 0.3), (2.25, 20.0, 0.1), (0.37, 3.5, 0.28),
                      (0.81, 17.0, 0.2), (12, 9.0, 0.05), (1.0, 5.0, 0.6)]:
        eta = 1.7
        tau = np.linspace(eta + 0.5, eta + 25, 40)
        h = 1e-4
        big, m_deta = pm.term_shapes(q, tau, eta, 1.0, eps, k)
        d_tau = (psi(q, tau + h, eta, eps, k) - psi(q, tau - h, eta, eps, k)) / (2 * h)
        d_eta = (psi(q, tau, eta + h, eps, k) - psi(q, tau, eta - h, eps, k)) / (2 * h)
        scale = np.abs(big).max()
        e30 = np.abs(big - d_tau).max() / scale
        e31 = np.abs(m_deta + d_eta).max() / np.abs(m_deta).max()

        def phi(ta, et):
            return np.exp((ta - k * et) / eps) * psi(q, ta, et, eps, k)
        hh = 1e-3
        p0 = phi(tau, eta)
        ptt = (phi(tau + hh, eta) - 2 * p0 + phi(tau - hh, eta)) / hh ** 2
        pee = (phi(tau, eta + hh) - 2 * p0 + phi(tau, eta - hh)) / hh ** 2
        e27 = np.abs(pee - ptt - p0).max() / np.abs(p0).max()
        print(f"q={q:<5} eps={eps:<5} k={k:<5} Eq30 {e30:.1e}  Eq31 {e31:.1e}"
              f"  Eq27 {e27:.1e}")
        worst = max(worst, e30, e31, e27)
    # alpha_z(r~) of Eq. (37) against alpha' + alpha/r~ of Eq. (35).
    kap, n, ra, c_r = 0.7, 3, 1.1, 2.0
    r = np.linspace(0.1, ra, 30)

    def alpha(x):
        return c_r * ((n + 1) / (kap * ra) * special.j1(kap * x)
                      / special.j0(kap * ra) - (x / ra) ** n)
    alz = (n + 1) * c_r / ra * (special.j0(kap * r) / special.j0(kap * ra)
                                - (r / ra) ** (n - 1))
    h = 1e-5
    alz_fd = (alpha(r + h) - alpha(r - h)) / (2 * h) + alpha(r) / r
    e37 = np.abs(alz - alz_fd).max() / np.abs(alz).max()
    print(f"Eq37 vs alpha'+alpha/r {e37:.1e}; alpha_z(r_a) = {alz[-1]:.1e}")
    worst = max(worst, e37, abs(alz[-1]))
    print(f"worst {worst:.1e}")
    return 0 if worst < 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
