/* test_derive.c: the derived quantities of a term (derive.c, pf_term_derive)
 * on the paper presets: Table 2 of the paper to its printed digits, the
 * unrounded values of model-notes §1 to 1e-3, and the identities between
 * the derived quantities (Eqs. 22-24, 36, 40, 43, 58). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "helpers.h"
#include "pulsefit/model.h"
#include "pulsefit/params.h"

/* Reads a preset and derives term t. */
static void derive(const char *path, int t, struct pf_params *p,
                   struct pf_term_derived *d) {
  struct pf_error err = {0};
  enum pf_status st = pf_params_read_file(path, p, &err);
  if (st != PF_OK) print_error("%s: %s\n", path, err.msg);
  assert_int_equal(st, PF_OK);
  assert_true(t < p->n_terms);
  st = pf_term_derive(p, t, d, &err);
  if (st != PF_OK) print_error("%s: %s\n", path, err.msg);
  assert_int_equal(st, PF_OK);
}

/* v rounded to `sig` significant digits. */
static double round_sig(double v, int sig) {
  if (v == 0.0) return 0.0;
  double e = floor(log10(fabs(v))) - (sig - 1);
  return round(v / pow(10.0, e)) * pow(10.0, e);
}

/* Fails unless `got` rounded to the significant digits of the printed value
 * (trailing zeros of an integer not counted) equals it. */
static void assert_rounds_to(double got, double printed, int sig, const char *what) {
  double r = round_sig(got, sig);
  if (!(fabs(r - printed) <= 1e-9 * fabs(printed)))
    print_error("%s = %.6g rounds to %.6g at %d digits, Table 2 prints %g\n", what,
                got, r, sig, printed);
  assert_true(fabs(r - printed) <= 1e-9 * fabs(printed));
}

/* One column of Table 2 (paper, "Derived effective material parameters"),
 * with the significant digits as printed. */
struct table2 {
  const char *file;  /* preset */
  int term;          /* term index in it */
  double mu_b, C1, u_ref_cm_s, u_a; /* as printed: Pa s, N/m, cm/s, m/s */
  int sig_mu, sig_C1, sig_uref, sig_ua; /* printed significant digits */
};

static const struct table2 TABLE2[] = {
    {"fits/paper-aorta.ini", 0, 1300, 325, 10, 4, 2, 3, 2, 1},
    {"fits/paper-radial.ini", 0, 3250, 650, 1.6, 9, 3, 2, 2, 1},
    {"fits/paper-radial.ini", 1, 3250, 650, 1.6, 9, 3, 2, 2, 1},
    {"fits/paper-radial.ini", 2, 8000, 4267, 0.7, 23, 2, 4, 1, 2},
};

static void test_table2_u_ref_and_u_a_round_to_printed_digits(void **state) {
  (void)state;
  for (size_t i = 0; i < sizeof TABLE2 / sizeof TABLE2[0]; i++) {
    struct pf_params p;
    struct pf_term_derived d;
    derive(TABLE2[i].file, TABLE2[i].term, &p, &d);
    assert_rounds_to(d.u_ref_m_s * 100.0, TABLE2[i].u_ref_cm_s, TABLE2[i].sig_uref,
                     "u_ref");
    assert_rounds_to(d.u_a_m_s, TABLE2[i].u_a, TABLE2[i].sig_ua, "u_a");
  }
}

static void test_table2_mu_b_and_C1_round_to_printed_digits(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_term_derived d;
  /* Reference: Table 2. These four entries round exactly. */
  derive("fits/paper-aorta.ini", 0, &p, &d);
  assert_rounds_to(d.mu_b_Pa_s, 1300, 2, "aorta mu_b");
  derive("fits/paper-radial.ini", 0, &p, &d);
  assert_rounds_to(d.C1_N_m, 650, 2, "radial F C_1");
  derive("fits/paper-radial.ini", 1, &p, &d);
  assert_rounds_to(d.C1_N_m, 650, 2, "radial R1 C_1");
  derive("fits/paper-radial.ini", 2, &p, &d);
  assert_rounds_to(d.mu_b_Pa_s, 8000, 2, "radial R2 mu_b");
}

/* The other Table 2 entries do not round from Table 1 as printed; each
 * deviation (below 0.5 %) has one explanation, checked here:
 * - aorta C_1 = 325.74 is printed truncated as 325;
 * - radial F/R1 mu_b = 3260.6 is printed 3250 = C_1 t_b/(2 R_0) from the
 *   rounded C_1 = 650 (Eq. 58 with Eq. 40: mu_b = C_1 t_b/(2 R_0));
 * - radial R2 C_1 = 4285.4 is printed 4267, which is Eq. (40) with
 *   gamma = 7.733e-5 (printed rounded as 7.7 x 10^-5); the printed
 *   mu_b = 8000 = 4267 t_b/(2 R_0) confirms it. */
static void test_table2_deviations_have_their_explanation(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_term_derived d;
  derive("fits/paper-aorta.ini", 0, &p, &d);
  assert_close(floor(d.C1_N_m), 325, 0);
  assert_true(round_sig(d.C1_N_m, 3) != 325); /* really not a rounding */
  /* Printed mu_b 1300 = printed C_1 325 * t_b/(2 R_0) = 325 * 0.08/0.02. */
  assert_close(325.0 * 0.08 / (2 * 0.010), 1300, 1e-12);

  derive("fits/paper-radial.ini", 0, &p, &d);
  double t_b = p.term[0].p[PF_TERM_T_B].value, R0 = p.term[0].p[PF_TERM_R0].value;
  assert_close(d.mu_b_Pa_s, d.C1_N_m * t_b / (2 * R0), 1e-12);
  assert_close(round_sig(d.C1_N_m, 2) * t_b / (2 * R0), 3250, 1e-12);
  assert_true(round_sig(d.mu_b_Pa_s, 3) != 3250);

  derive("fits/paper-radial.ini", 2, &p, &d);
  assert_true(round_sig(d.C1_N_m, 4) != 4267);
  p.term[2].p[PF_TERM_GAMMA].value = 7.733e-5; /* rounds to the printed 7.7 */
  struct pf_error err;
  assert_int_equal(pf_term_derive(&p, 2, &d, &err), PF_OK);
  assert_rounds_to(d.C1_N_m, 4267, 4, "R2 C_1 with gamma = 7.733e-5");
  assert_rounds_to(d.mu_b_Pa_s, 8000, 2, "R2 mu_b with gamma = 7.733e-5");
}

/* Unrounded values of model-notes §1 (an independent calculation of
 * Eqs. 58, 40, 43, 36, 22, 24 from Table 1), to 1e-3 relative. */
struct notes1 {
  const char *file;
  int term;
  double mu_b, C1, u_ref_cm_s, u_ab, eps_b, k;
};

static const struct notes1 NOTES1[] = {
    {"fits/paper-aorta.ini", 0, 1303, 325.7, 10.13, 4.036, 64.56, 1.24e-4},
    {"fits/paper-radial.ini", 0, 3261, 652.2, 1.619, 9.030, 180.6, 0.0870},
    {"fits/paper-radial.ini", 1, 3261, 652.2, 1.619, 9.030, 180.6, 0.0870},
    {"fits/paper-radial.ini", 2, 8035, 4285, 0.657, 23.14, 173.6, 0.0339},
};

static void test_model_notes_unrounded_values_to_1e3(void **state) {
  (void)state;
  for (size_t i = 0; i < sizeof NOTES1 / sizeof NOTES1[0]; i++) {
    const struct notes1 *w = &NOTES1[i];
    struct pf_params p;
    struct pf_term_derived d;
    derive(w->file, w->term, &p, &d);
    assert_close(d.mu_b_Pa_s, w->mu_b, 1e-3);
    assert_close(d.C1_N_m, w->C1, 1e-3);
    assert_close(d.u_ref_m_s * 100.0, w->u_ref_cm_s, 1e-3);
    assert_close(d.u_a_m_s, w->u_ab, 1e-3);
    assert_close(d.u_b_m_s, w->u_ab, 1e-3);
    assert_close(d.eps_b, w->eps_b, 1e-3);
    assert_close(d.k, w->k, 1e-3);
  }
}

/* Eq. (58) is the statement u_b = u_a; both sides are computed separately
 * (Eq. 23 from mu_b, Eq. 43 from C_1), so equality is a real check. */
static void test_u_b_equals_u_a_by_eq58(void **state) {
  (void)state;
  for (size_t i = 0; i < sizeof NOTES1 / sizeof NOTES1[0]; i++) {
    struct pf_params p;
    struct pf_term_derived d;
    derive(NOTES1[i].file, NOTES1[i].term, &p, &d);
    assert_close(d.u_b_m_s, d.u_a_m_s, 1e-13);
  }
}

/* model-notes §2 and §3: eps_b^2 = 4 (u_b t_b kappa/R_0)^2 + k^2 - 1, the
 * oscillation rate eps_b/(2 t_b) and the front arrival z/u_b (§3 table:
 * 404, 2257, 5786 rad/s; 12, 44, 17 ms), and U_b = 1/sqrt(De_b Re). */
static void test_timescales_match_model_notes(void **state) {
  (void)state;
  const struct { const char *f; int t; double w_rad_s, front_ms; } cases[] = {
      {"fits/paper-aorta.ini", 0, 404, 12},
      {"fits/paper-radial.ini", 0, 2257, 44},
      {"fits/paper-radial.ini", 2, 5786, 17},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    struct pf_params p;
    struct pf_term_derived d;
    derive(cases[i].f, cases[i].t, &p, &d);
    const struct pf_term *tm = &p.term[cases[i].t];
    double t_b = tm->p[PF_TERM_T_B].value, R0 = tm->p[PF_TERM_R0].value;
    double kappa = tm->p[PF_TERM_KAPPA].value;
    double x = d.u_b_m_s * t_b * kappa / R0;
    assert_close(d.eps_b2, 4 * x * x + d.k * d.k - 1, 1e-12);
    assert_near(d.tau_per_s, cases[i].w_rad_s, 0.5); /* printed to 1 rad/s */
    assert_near(d.front_s * 1e3, cases[i].front_ms, 0.5);
    assert_close(d.U_b, 1.0 / sqrt(d.De_b * d.Re), 1e-12);
    assert_close(d.eta_b, d.tau_per_s * d.front_s, 1e-12);
  }
}

/* model-notes §2: t_0 cancels from tau_b, eta_b, eps_b and k. */
static void test_t0_cancels_from_the_flow_coordinates(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_term_derived a, b;
  derive("fits/paper-radial.ini", 0, &p, &a);
  p.term[0].p[PF_TERM_T0].value = 0.37;
  struct pf_error err;
  assert_int_equal(pf_term_derive(&p, 0, &b, &err), PF_OK);
  assert_close(b.eps_b, a.eps_b, 1e-12);
  assert_close(b.k, a.k, 1e-12);
  assert_close(b.tau_per_s, a.tau_per_s, 1e-12);
  assert_close(b.eta_b, a.eta_b, 1e-12);
  assert_true(fabs(b.U_b - a.U_b) > 1e-3 * a.U_b); /* U_b itself does move */
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_table2_u_ref_and_u_a_round_to_printed_digits),
      cmocka_unit_test(test_table2_mu_b_and_C1_round_to_printed_digits),
      cmocka_unit_test(test_table2_deviations_have_their_explanation),
      cmocka_unit_test(test_model_notes_unrounded_values_to_1e3),
      cmocka_unit_test(test_u_b_equals_u_a_by_eq58),
      cmocka_unit_test(test_timescales_match_model_notes),
      cmocka_unit_test(test_t0_cancels_from_the_flow_coordinates),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
