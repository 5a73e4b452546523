/* test_peripheral_beats.c: beat detection at peripheral sites (issue 14,
 * section 2). Radial and brachial pulses carry a strong dicrotic or
 * reflected wave whose rise must not be taken for a new beat, whether the
 * recording is one cycle or many. One test per case: a steep dicrotic wave
 * (one cycle and five, at the 99 Hz of a 1-D network model's output and at
 * 128 Hz), a forward-model radial pulse with a strong reflected term, and
 * the measured radial averages of the shared SphygmoCor exports tiled. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "pulsefit/params.h"
#include "pulsefit/synth.h"
#include "pulsefit/waveform.h"

static double gauss1(double t, double c, double w) { return exp(-0.5 * (t - c) * (t - c) / (w * w)); }

/* A radial-like beat of 1 s: a sharp forward wave, a shoulder, a deep
 * notch and a dicrotic wave of 22 mmHg rising almost as steeply as the
 * upstroke, on a decaying diastole. */
static double dicrotic(double t) {
  double u = fmod(t, 1.0);
  return 75 + 8 * exp(-u / 0.6) + 40 * gauss1(u, 0.12, 0.04) + 14 * gauss1(u, 0.24, 0.06) +
         22 * gauss1(u, 0.50, 0.045);
}

/* The representative beat of samples p[0..n-1] at rate. */
static struct pf_beat *beat_of(const double *p, size_t n, double rate,
                               struct pf_input_report *rep) {
  struct pf_recording *r = pf_recording_alloc(n, rate);
  assert_non_null(r);
  memcpy(r->p_mmhg, p, n * sizeof *p);
  memset(rep, 0, sizeof *rep);
  struct pf_beat *b = NULL;
  struct pf_error err = {0};
  enum pf_status st = pf_beat_from_recording(r, &b, rep, &err);
  if (st != PF_OK) print_error("%s\n", err.msg);
  assert_int_equal(st, PF_OK);
  pf_recording_free(r);
  return b;
}

static void check_dicrotic(int cycles, double rate) {
  size_t n = (size_t)lround(cycles * rate);
  double *p = malloc(n * sizeof *p);
  for (size_t i = 0; i < n; i++) p[i] = dicrotic((double)i / rate);
  struct pf_input_report rep;
  struct pf_beat *b = beat_of(p, n, rate, &rep);
  assert_near(b->period_s, 1.0, 1.01 / rate);
  if (cycles > 1) {
    assert_true(rep.continuous);
    assert_true(rep.beats_found >= cycles - 2);
    assert_near(rep.period_median_s, 1.0, 1.01 / rate);
    assert_int_equal(rep.beats_rejected, 0);
  }
  pf_beat_free(b);
  free(p);
}

static void test_steep_dicrotic_wave_one_cycle_99_hz(void **state) {
  (void)state;
  check_dicrotic(1, 99);
}

static void test_steep_dicrotic_wave_five_cycles_99_hz(void **state) {
  (void)state;
  check_dicrotic(5, 99); /* was 8 beats of 0.5 s: HR 121 against 60 */
}

static void test_steep_dicrotic_wave_five_cycles_128_hz(void **state) {
  (void)state;
  check_dicrotic(5, 128);
}

/* The forward model (Eq. 21) at a radial site whose reflected term R1 is
 * 15 x the figure set's: the reflected wave rises from a notch at the
 * diastolic level to half the pulse pressure. */
static void test_forward_model_radial_strong_reflection(void **state) {
  (void)state;
  struct pf_params prm;
  struct pf_error err = {0};
  enum pf_status st = pf_params_read_file("tests/data/radial-strong-reflection.ini", &prm, &err);
  if (st != PF_OK) print_error("%s\n", err.msg);
  assert_int_equal(st, PF_OK);
  for (int k = 0; k < 2; k++) {
    double rate = k ? 128 : 99;
    struct pf_beat *one = NULL;
    assert_int_equal(pf_synth_beat(&prm, 0, rate, 1.0, 0, 1, &one, &err), PF_OK);
    size_t n = 5 * one->n;
    double *p = malloc(n * sizeof *p);
    for (size_t i = 0; i < n; i++) p[i] = one->p_mmhg[i % one->n];
    struct pf_input_report rep;
    struct pf_beat *b = beat_of(p, n, rate, &rep);
    assert_near(rep.period_median_s, (double)one->n / rate, 1.01 / rate);
    assert_int_equal(rep.beats_rejected, 0);
    pf_beat_free(b);
    b = beat_of(one->p_mmhg, one->n, rate, &rep); /* one cycle */
    assert_near(b->period_s, (double)one->n / rate, 1e-12);
    pf_beat_free(b);
    pf_beat_free(one);
    free(p);
  }
}

/* The measured radial average pulses of the shared CvMS exports, tiled to
 * five cycles, give back their own period. */
static void test_shared_radial_averages_tiled(void **state) {
  (void)state;
  const char *files[] = {"pwa_rev100_radial_4col.txt", "pwa_rev130_radial_4col.txt",
                         "pwa_rev130_radial_7col_avi.txt", "pwa_rev130_simulation_7col.txt",
                         "waveblock_no_header_young.txt", "waveblock_no_header_hypertensive.txt"};
  char path[1024];
  snprintf(path, sizeof path, "%s/datasets/raw/sphygmocor-cvms/%s", pf_test_shared_dir(), files[0]);
  if (!pf_test_exists(path)) skip();
  for (size_t f = 0; f < sizeof files / sizeof files[0]; f++) {
    snprintf(path, sizeof path, "%s/datasets/raw/sphygmocor-cvms/%s", pf_test_shared_dir(),
             files[f]);
    struct pf_beat *one = NULL;
    struct pf_error err = {0};
    struct pf_input_report rep;
    assert_int_equal(pf_beat_read(path, NULL, &one, &rep, &err), PF_OK);
    size_t n = 5 * one->n;
    double *p = malloc(n * sizeof *p);
    for (size_t i = 0; i < n; i++) p[i] = one->p_mmhg[i % one->n];
    struct pf_beat *b = beat_of(p, n, one->rate_hz, &rep);
    if (fabs(rep.period_median_s - one->period_s) > 1.01 / one->rate_hz)
      print_error("%s: period %.3f s, the pulse's %.3f s\n", files[f], rep.period_median_s,
                  one->period_s);
    assert_near(rep.period_median_s, one->period_s, 1.01 / one->rate_hz);
    pf_beat_free(b);
    pf_beat_free(one);
    free(p);
  }
}

/* A joint fit of beats more than 10 % apart in length is refused (exit 3)
 * before fitting, with nothing written: not one heartbeat at two sites. */
static void test_joint_fit_refuses_beats_of_different_periods(void **state) {
  (void)state;
  char text[2][65536];
  const double period[2] = {1.0, 0.8};
  const char *path[2];
  for (int k = 0; k < 2; k++) {
    size_t m = (size_t)snprintf(text[k], sizeof text[k], "time_s,pressure_mmHg\n");
    for (int i = 0; i < (int)(period[k] * 128); i++)
      m += (size_t)snprintf(text[k] + m, sizeof text[k] - m, "%.6f,%.4f\n", i / 128.0,
                            dicrotic(i / 128.0));
    path[k] = pf_test_write_temp(text[k], ".csv");
  }
  char a[600], r[600];
  snprintf(a, sizeof a, "aorta=%s", path[0]);
  snprintf(r, sizeof r, "radial=%s", path[1]);
  char out[600];
  snprintf(out, sizeof out, "%s/o", pf_test_temp_dir());
  struct pf_run run = pf_run_cli("fit", a, r, "--params", "fits/pair.ini", "-o", out, NULL);
  assert_int_equal(run.status, 3);
  assert_non_null(strstr(run.err, "its beat lasts 0.797 s (HR 75/min)"));
  assert_non_null(strstr(run.err, "1.000 s (HR 60/min): more than 10 % apart"));
  assert_false(pf_test_exists(out));
  pf_run_free(&run);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_steep_dicrotic_wave_one_cycle_99_hz),
      cmocka_unit_test(test_steep_dicrotic_wave_five_cycles_99_hz),
      cmocka_unit_test(test_steep_dicrotic_wave_five_cycles_128_hz),
      cmocka_unit_test(test_forward_model_radial_strong_reflection),
      cmocka_unit_test(test_shared_radial_averages_tiled),
      cmocka_unit_test(test_joint_fit_refuses_beats_of_different_periods),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
