/* test_batch_velocity.c: velocity recordings in `pulsefit batch`
 * (docs/formats.md "Velocity recordings in a batch", docs/cli.md): in a
 * folder STEM_u.csv goes with STEM.csv, in a manifest the column aorta.u;
 * summary.csv says which rows had velocity (velocity_files,
 * SITE.velocity_recordings, SITE.velocity_rmse_m_s) and so does the u_c
 * table of `pulsefit index`; the velocity narrows u_c (the same pressure
 * beat fitted with and without it); a bad velocity file is one error row
 * naming the file and line while the other inputs are fitted (exit 4); a
 * STEM_u.csv without its STEM.* is an error row, not a pressure fit; bad
 * manifest columns exit 3. Fits are short (--profile off, 2 starts). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "base/util.h"
#include "pulsefit/model.h"
#include "pulsefit/params.h"
#include "pulsefit/synth.h"

#define RECOVERY "fits/recovery-aorta.ini"
#define FAST "--profile", "off", "--starts", "2", "--confirm-runs", "0", "--no-stages", "-j", "1"

static void write_text(const char *path, const char *text) {
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

/* A weak-flow beat of the recovery preset (peak flow ~0.4 m/s: pressure
 * alone pins u_c poorly, test_velocity.c) as DIR/NAME.csv, its <u> of
 * Eq. (60) with 3 cm/s noise as DIR/NAME_u.csv in cm/s, and the
 * parameter file as DIR/../weak.ini (written once). */
static void write_beat(const char *dir, const char *name, int velocity, char *ini, size_t size) {
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  assert_int_equal(pf_params_read_file(RECOVERY, p, &err), PF_OK);
  p->term[0].p[PF_TERM_C].value *= 0.25;
  struct pf_beat *b = NULL;
  char path[512];
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 11, &b, &err), PF_OK);
  snprintf(path, sizeof path, "%s/%s.csv", dir, name);
  assert_int_equal(pf_beat_write_csv(b, path, &err), PF_OK);
  snprintf(ini, size, "%s.weak.ini", dir);
  FILE *f = fopen(ini, "w");
  assert_non_null(f);
  assert_int_equal(pf_params_write(p, f), PF_OK);
  fclose(f);
  if (velocity) {
    enum { NV = 102 };
    double t[NV], u[NV];
    struct pf_model m;
    assert_int_equal(pf_model_init(&m, p, 0, &err), PF_OK);
    for (int j = 0; j < NV; j++) t[j] = j / 128.0;
    struct pf_model_out o = {.u_m_s = u};
    assert_int_equal(pf_model_eval(&m, t, NV, &o), PF_OK);
    struct pf_rng r;
    pf_rng_seed(&r, 13, PF_RNG_STREAM_SYNTH);
    snprintf(path, sizeof path, "%s/%s_u.csv", dir, name);
    f = fopen(path, "w");
    assert_non_null(f);
    fprintf(f, "time_s,velocity (cm/s)\n");
    for (int j = 0; j < NV; j++) fprintf(f, "%.6f,%.5f\n", t[j], 100 * (u[j] + 0.03 * pf_rng_normal(&r)));
    fclose(f);
  }
  pf_beat_free(b);
  free(p);
}

static char *slurp(const char *dir, const char *name) {
  char p[512];
  snprintf(p, sizeof p, "%s/%s", dir, name);
  char *s = pf_test_read_file(p);
  if (s == NULL) fail_msg("missing %s", p);
  return s;
}

/* The cell of column key in the line of table text whose first cell is id
 * (a copy, "" when empty; the quotes of a quoted cell dropped, "" inside
 * one left as is). */
static char *cell(const char *text, const char *id, const char *key) {
  const char *nl = strchr(text, '\n');
  int col = -1, k = 0;
  for (const char *c = text, *start = text; c <= nl; c++)
    if (*c == ',' || c == nl) {
      if ((size_t)(c - start) == strlen(key) && strncmp(start, key, strlen(key)) == 0) col = k;
      k++;
      start = c + 1;
    }
  if (col < 0) fail_msg("no column %s", key);
  char pat[128];
  snprintf(pat, sizeof pat, "\n%s,", id);
  const char *line = strstr(text, pat);
  if (line == NULL) fail_msg("no row %s", id);
  line++;
  for (int i = 0; i < col; i++) {
    int q = 0;
    while (*line && (q || *line != ',')) q ^= *line++ == '"';
    line++;
  }
  size_t len = 0;
  for (int q = 0; line[len] && line[len] != '\n' && (q || line[len] != ','); len++) q ^= line[len] == '"';
  if (len >= 2 && line[0] == '"' && line[len - 1] == '"') return strndup(line + 1, len - 2);
  return strndup(line, len);
}

static double num(const char *text, const char *id, const char *key) {
  char *c = cell(text, id, key);
  double v = c[0] ? strtod(c, NULL) : NAN;
  free(c);
  return v;
}

/* A folder: P1 with its velocity, P2 with a velocity file of ambiguous
 * unit, P3 the same beat as P1 without velocity, P4_u.csv alone. */
static void test_batch_folder_velocity_files(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir();
  char ini[512], path[512];
  write_beat(dir, "P1_aorta", 1, ini, sizeof ini);
  write_beat(dir, "P2_aorta", 0, ini, sizeof ini);
  write_beat(dir, "P3_aorta", 0, ini, sizeof ini);
  snprintf(path, sizeof path, "%s/P2_aorta_u.csv", dir);
  write_text(path, "t,u\n0,0\n0.2,5\n0.4,6\n0.6,4\n0.79,1\n");
  snprintf(path, sizeof path, "%s/P4_u.csv", dir);
  write_text(path, "t,u\n0,0\n0.2,0.5\n0.4,0.6\n0.6,0.4\n0.79,0.1\n");
  struct pf_run r = pf_run_cli("batch", dir, "--params", ini, "-o", out, FAST, NULL);
  assert_int_equal(r.status, 4); /* P2 and P4 are errors: "some are not ok" */
  /* the progress lines: P2's is one line naming the file and what is wrong */
  const char *p2 = strstr(r.err, "P2_aorta: failed: ");
  assert_non_null(p2);
  char *l2 = strndup(p2, strcspn(p2, "\n"));
  assert_non_null(strstr(l2, "P2_aorta_u.csv"));
  assert_non_null(strstr(l2, "could be m/s or cm/s"));
  free(l2);
  char *sum = slurp(out, "summary.csv");
  /* four rows: P1..P3 and P4_u; no row of their own for the velocity files */
  assert_null(strstr(sum, "\nP1_aorta_u,"));
  assert_null(strstr(sum, "\nP2_aorta_u,"));
  char *st[4] = {cell(sum, "P1_aorta", "status"), cell(sum, "P2_aorta", "status"),
                 cell(sum, "P3_aorta", "status"), cell(sum, "P4_u", "status")};
  assert_true(strcmp(st[0], "ok") == 0 || strcmp(st[0], "flagged") == 0);
  assert_string_equal(st[1], "error");
  assert_true(strcmp(st[2], "ok") == 0 || strcmp(st[2], "flagged") == 0);
  assert_string_equal(st[3], "error");
  for (int k = 0; k < 4; k++) free(st[k]);
  char *m4 = cell(sum, "P4_u", "message");
  assert_non_null(strstr(m4, "named as a velocity recording of P4 (P4_u.csv)"));
  free(m4);
  char *vf = cell(sum, "P1_aorta", "velocity_files");
  assert_non_null(strstr(vf, "P1_aorta_u.csv"));
  free(vf);
  vf = cell(sum, "P3_aorta", "velocity_files");
  assert_string_equal(vf, "");
  free(vf);
  char *sha = cell(sum, "P1_aorta", "inputs_sha256"); /* pressure;velocity */
  assert_int_equal(strlen(sha), 2 * 64 + 1);
  free(sha);
  assert_true(num(sum, "P1_aorta", "aorta.velocity_recordings") == 1);
  assert_true(num(sum, "P3_aorta", "aorta.velocity_recordings") == 0);
  double vr = num(sum, "P1_aorta", "aorta.velocity_rmse_m_s");
  assert_true(vr > 0.02 && vr < 0.04); /* the 3 cm/s noise */
  assert_true(isnan(num(sum, "P3_aorta", "aorta.velocity_rmse_m_s")));
  /* The same pressure beat: with its velocity u_c's standard error is far
   * smaller (test_velocity.c: 0.063 against ~0.4 m/s from pressure). */
  double se1 = num(sum, "P1_aorta", "aorta.u_c_stderr_m_s"),
         se3 = num(sum, "P3_aorta", "aorta.u_c_stderr_m_s");
  print_message("u_c stderr: with velocity %.4g, pressure alone %.4g m/s\n", se1, se3);
  assert_true(se1 > 0 && se1 < 0.5 * se3);
  free(sum);
  pf_run_free(&r);
  /* The u_c table says which rows had velocity. */
  char tab[600];
  snprintf(tab, sizeof tab, "%s/uc.csv", out);
  r = pf_run_cli("index", out, "-o", tab, "--quiet", NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char *ix = slurp(out, "uc.csv");
  assert_true(num(ix, "P1_aorta", "velocity_recordings") == 1);
  assert_true(num(ix, "P3_aorta", "velocity_recordings") == 0);
  assert_true(num(ix, "P1_aorta", "velocity_rmse_m_s") > 0.02);
  free(ix);
}

/* A manifest: the column aorta.u; a missing velocity file is that row's
 * error; bad velocity columns are the manifest's error (exit 3). */
static void test_batch_manifest_velocity_column(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir();
  char ini[512], man[512];
  write_beat(dir, "A", 1, ini, sizeof ini);
  snprintf(man, sizeof man, "%s/manifest.csv", dir);
  write_text(man, "id,aorta,aorta.u\nm1,A.csv,A_u.csv\nm2,A.csv,missing_u.csv\n");
  struct pf_run r = pf_run_cli("batch", "--manifest", man, "--params", ini, "-o", out, FAST, NULL);
  assert_int_equal(r.status, 4);
  pf_run_free(&r);
  char *sum = slurp(out, "summary.csv");
  char *s1 = cell(sum, "m1", "status"), *s2 = cell(sum, "m2", "status");
  char *m2 = cell(sum, "m2", "message"), *v1 = cell(sum, "m1", "velocity_files");
  assert_true(strcmp(s1, "ok") == 0 || strcmp(s1, "flagged") == 0);
  assert_string_equal(s2, "error");
  assert_non_null(strstr(m2, "missing_u.csv"));
  assert_non_null(strstr(v1, "A_u.csv"));
  assert_true(num(sum, "m1", "aorta.velocity_recordings") == 1);
  free(s1);
  free(s2);
  free(m2);
  free(v1);
  free(sum);
  const char *bad[][2] = {{"id,radial.u\nx,A_u.csv\n", "needs the columns id and aorta"},
                          {"id,aorta,radial.u\nx,A.csv,A_u.csv\n", "no column radial"},
                          {"id,aorta,aorta.u\nx,,A_u.csv\ny,A.csv,\n", "has no file"},
                          {"id,aorta,radial,radial.u\nx,A.csv,,A_u.csv\n", "but no radial file"},
                          {"id,aorta,aorta.u\nx,A.csv,../A_u.csv\n", "outside the manifest"}};
  for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
    write_text(man, bad[i][0]);
    r = pf_run_cli("batch", "--manifest", man, "--params", ini, "-o", out, FAST, NULL);
    if (r.status != 3 || strstr(r.err, bad[i][1]) == NULL)
      fail_msg("case %zu: exit %d: %s", i, r.status, r.err);
    pf_run_free(&r);
  }
}

/* ID_aortic.csv + ID_radial.csv + ID_radial_u.csv with --pair-params:
 * one joint input ID whose radial site has the velocity. */
static void test_batch_pair_with_a_radial_velocity(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir();
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  assert_int_equal(pf_params_read_file("fits/pair.ini", p, &err), PF_OK);
  char path[512];
  const char *tail[2] = {"aortic", "radial"};
  for (int s = 0; s < 2; s++) {
    struct pf_beat *b = NULL;
    assert_int_equal(pf_synth_beat(p, s, 128, 0.8, 0.5, 3 + s, &b, &err), PF_OK);
    snprintf(path, sizeof path, "%s/Q_%s.csv", dir, tail[s]);
    assert_int_equal(pf_beat_write_csv(b, path, &err), PF_OK);
    pf_beat_free(b);
  }
  enum { NV = 102 };
  double t[NV], u[NV];
  struct pf_model m;
  assert_int_equal(pf_model_init(&m, p, 1, &err), PF_OK);
  for (int j = 0; j < NV; j++) t[j] = j / 128.0;
  struct pf_model_out o = {.u_m_s = u};
  assert_int_equal(pf_model_eval(&m, t, NV, &o), PF_OK);
  snprintf(path, sizeof path, "%s/Q_radial_u.csv", dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "t_s,u_m_s\n");
  for (int j = 0; j < NV; j++) fprintf(f, "%.6f,%.6f\n", t[j], u[j]);
  fclose(f);
  free(p);
  struct pf_run r = pf_run_cli("batch", dir, "--params", "fits/aorta.ini", "--pair-params",
                               "fits/pair.ini", "-o", out, FAST, "--maxeval", "3000", NULL);
  if (r.status != 0 && r.status != 4) fail_msg("exit %d: %s", r.status, r.err);
  pf_run_free(&r);
  char *sum = slurp(out, "summary.csv");
  assert_null(strstr(sum, "\nQ_radial_u,"));
  char *vf = cell(sum, "Q", "velocity_files");
  assert_non_null(strstr(vf, "Q_radial_u.csv"));
  free(vf);
  assert_true(num(sum, "Q", "aorta.velocity_recordings") == 0);
  assert_true(num(sum, "Q", "radial.velocity_recordings") == 1);
  free(sum);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_batch_folder_velocity_files),
      cmocka_unit_test(test_batch_manifest_velocity_column),
      cmocka_unit_test(test_batch_pair_with_a_radial_velocity),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
