/* test_index.c: `pulsefit index` against a hand-built batch output: a
 * summary.csv written here with known values (ok, poor by each limit, not
 * converged, a joint aorta+radial row, a failed row with its report and an
 * error row without one). Every number of the table, the JSON form and the
 * cohort summary is checked. The expected table cells are the summary's own
 * values (copied through) and (hi - lo) / u_c worked by hand; the quartiles
 * are numpy 1.24 numpy.quantile(x, [0.25, 0.5, 0.75]) (method 'linear').
 * The patient id and brachial SBP/DBP of a summary export are copied from
 * the batch summary (or the id stands in for a missing patient id). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "io/csvio.h"
#include "io/jsonread.h"

static const char HEADER[] =
    "id,files,status,message,rmse_mmHg,dense_max_dev_mmHg,r2,aorta.u_c_m_s,aorta.u_c_stderr_m_s,"
    "radial.u_c_m_s,radial.u_c_stderr_m_s,aorta.rmse_mmHg,aorta.dense_max_dev_mmHg,aorta.r2,"
    "aorta.u_c_ci95_lo_m_s,aorta.u_c_ci95_hi_m_s,aorta.u_c_ci95_method,aorta.sbp_mmHg,"
    "aorta.dbp_mmHg,aorta.pp_mmHg,aorta.map_mmHg,aorta.hr_per_min,aorta.aix_pct,aorta.aix75_pct,"
    "radial.rmse_mmHg,radial.dense_max_dev_mmHg,radial.r2,radial.u_c_ci95_lo_m_s,"
    "radial.u_c_ci95_hi_m_s,radial.u_c_ci95_method,radial.sbp_mmHg,radial.dbp_mmHg,"
    "radial.pp_mmHg,radial.map_mmHg,radial.hr_per_min,radial.aix_pct,radial.aix75_pct,"
    "evaluations,time_s,stem,outputs,aorta.u_c_ci95_set_m_s,aorta.u_c_identifiability,"
    "radial.u_c_ci95_set_m_s,radial.u_c_identifiability,flags\n";

/* The rows: P01 ok; P02 poor (RMSE); P03 failed (report names aorta); P04
 * error (no report); P05 joint: aorta ok, radial poor (deviation and CI);
 * P06 not converged; P07 ok. Empty radial / aorta blocks are 13 commas. */
#define NO_SITE ",,,,,,,,,,,,,"
static const char ROWS[] =
    "P01,p01.csv,ok,,0.4,1.2,0.998,0.5,0.05,,,0.4,1.2,0.998,0.4,0.6,profile,120,80,40,95,60,20,12.8"
    NO_SITE ",900,0.2,p01,x,0.4..0.6,identified,,,\n"
    "P02,p02.csv,ok,,1.5,0.9,0.97,0.3,0.03,,,1.5,0.9,0.97,0.25,0.36,wald,110,70,40,85,72,10,8.56"
    NO_SITE ",900,0.2,p02,x,0.25..0.36,identified,,,\n"
    "P03,p03.csv,failed,\"site aorta: flat line\",,,,,,,,,,,,,,,,,,,," NO_SITE ",0,0.01,p03,x,,,,,\n"
    "P04,p04.csv,error,p04.csv:3: bad cell,,,,,,,,,,,,,,,,,,,," NO_SITE ",,0.001,,,,,,,\n"
    "P05,a.csv;r.csv,ok,,0.7,2.5,0.99,0.7,0.07,0.9,0.2,0.6,1.9,0.995,0.6,0.85,profile,"
    "100,70,30,82,75,15,15,0.8,2.5,0.985,0.5,1.5,profile,125,68,57,83,75,-5,-5,"
    "1200,0.5,a+r,x,0.6..0.85,identified,0.5..1.5,identified,\n"
    "P06,p06.csv,not_converged,evaluation limit,0.5,1,0.99,0.4,0.02,,,0.5,1,0.99,0.35,0.45,profile,"
    "130,85,45,100,80,25,27.4" NO_SITE ",3000,0.9,p06,x,0.35..0.45,identified,,,\n"
    "P07,p07.csv,ok,,0.9,1.5,0.99,0.6,0.03,,,0.9,1.5,0.99,0.55,0.66,profile,115,75,40,90,65,18,13.2"
    NO_SITE ",900,0.2,p07,x,0.55..0.66,identified,,,\n";

/* A hand-built OUTDIR: summary.csv and the failed row's report. */
static const char *make_outdir(const char *rows) {
  const char *dir = pf_test_temp_dir();
  char p[512];
  snprintf(p, sizeof p, "%s/summary.csv", dir);
  FILE *f = fopen(p, "w");
  assert_non_null(f);
  fputs(HEADER, f);
  fputs(rows, f);
  fclose(f);
  snprintf(p, sizeof p, "%s/P03", dir);
  char cmd[600];
  snprintf(cmd, sizeof cmd, "mkdir -p %s", p);
  assert_int_equal(system(cmd), 0);
  snprintf(p, sizeof p, "%s/P03/p03.json", dir);
  f = fopen(p, "w");
  assert_non_null(f);
  fputs("{\"status\": \"failed\", \"inputs\": [{\"site\": \"aorta\", \"path\": \"p03.csv\"}]}\n", f);
  fclose(f);
  return dir;
}

/* A CSV table read back: rows of cells, the first row the header. */
struct table {
  int n;              /* rows including the header */
  int cols;           /* cells per row */
  char *cell[16][32]; /* [row][col] */
};

static enum pf_status keep(void *user, long line, size_t n, const char *const *f,
                           struct pf_error *err) {
  (void)line, (void)err;
  struct table *t = user;
  assert_true(t->n < 16 && n <= 32);
  t->cols = (int)n;
  for (size_t i = 0; i < n; i++) t->cell[t->n][i] = strdup(f[i]);
  t->n++;
  return PF_OK;
}

static void table_free(struct table *t) {
  for (int r = 0; r < t->n; r++)
    for (int c = 0; c < t->cols; c++) free(t->cell[r][c]);
}

/* The column of key in the header, or -1. */
static int column(const struct table *t, const char *key) {
  for (int c = 0; c < t->cols; c++)
    if (strcmp(t->cell[0][c], key) == 0) return c;
  return -1;
}

/* The cell of (row whose id and site are given, column key). */
static const char *cell(const struct table *t, const char *id, const char *site, const char *key) {
  int col = column(t, key), sc = column(t, "site");
  if (col < 0 || sc < 0) fail_msg("no column %s or site", key);
  for (int r = 1; r < t->n; r++)
    if (strcmp(t->cell[r][0], id) == 0 && strcmp(t->cell[r][sc], site) == 0) return t->cell[r][col];
  fail_msg("no row %s/%s", id, site);
  return NULL;
}

/* The number in a cell (NaN when empty). */
static double num(const struct table *t, const char *id, const char *site, const char *key) {
  const char *v = cell(t, id, site, key);
  return v[0] ? strtod(v, NULL) : NAN;
}

/* Checks the copied numbers of one line: u_c, stderr, CI, RMSE, deviation, R²
 * and the seven indices, against the values written in ROWS. */
static void check_copied(const struct table *t, const char *id, const char *site,
                         const double want[13]) {
  const char *keys[13] = {"u_c_m_s", "u_c_stderr_m_s", "u_c_ci95_lo_m_s", "u_c_ci95_hi_m_s",
                          "rmse_mmHg", "dense_max_dev_mmHg", "r2", "sbp_mmHg", "dbp_mmHg",
                          "pp_mmHg", "map_mmHg", "hr_per_min", "aix_pct"};
  for (int k = 0; k < 13; k++) {
    double got = num(t, id, site, keys[k]);
    if (isnan(want[k])) assert_true(isnan(got));
    else assert_close(got, want[k], 1e-12);
  }
}

static void test_index_table_has_every_value_flag_and_reason(void **state) {
  (void)state;
  const char *dir = make_outdir(ROWS);
  struct pf_run r = pf_run_cli("index", dir, NULL);
  assert_int_equal(r.status, 0);
  char p[512];
  snprintf(p, sizeof p, "%s/index.csv", dir);
  struct table t = {0};
  assert_int_equal(pf_csv_read(p, ',', 0, keep, &t, NULL), PF_OK);
  assert_int_equal(t.n, 9); /* header + 8 lines: P05 has two sites */
  assert_int_equal(t.cols, 31); /* 26 + the summary row's date, C_AGPH and HR + the two
                                   velocity columns */
  /* a summary without velocity columns (written before them): empty cells */
  assert_true(isnan(num(&t, "P01", "aorta", "velocity_recordings")));
  /* no patient_id column in this summary: the id stands in; no brachial values */
  assert_string_equal(t.cell[0][1], "patient_id");
  assert_string_equal(cell(&t, "P05", "radial", "patient_id"), "P05");
  assert_true(isnan(num(&t, "P01", "aorta", "brachial_sbp_mmHg")));
  const double p01[13] = {0.5, 0.05, 0.4, 0.6, 0.4, 1.2, 0.998, 120, 80, 40, 95, 60, 20};
  const double p02[13] = {0.3, 0.03, 0.25, 0.36, 1.5, 0.9, 0.97, 110, 70, 40, 85, 72, 10};
  const double p05a[13] = {0.7, 0.07, 0.6, 0.85, 0.6, 1.9, 0.995, 100, 70, 30, 82, 75, 15};
  const double p05r[13] = {0.9, 0.2, 0.5, 1.5, 0.8, 2.5, 0.985, 125, 68, 57, 83, 75, -5};
  const double p06[13] = {0.4, 0.02, 0.35, 0.45, 0.5, 1, 0.99, 130, 85, 45, 100, 80, 25};
  const double p07[13] = {0.6, 0.03, 0.55, 0.66, 0.9, 1.5, 0.99, 115, 75, 40, 90, 65, 18};
  const double none[13] = {NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN};
  check_copied(&t, "P01", "aorta", p01);
  check_copied(&t, "P02", "aorta", p02);
  check_copied(&t, "P03", "aorta", none);
  check_copied(&t, "P04", "", none);
  check_copied(&t, "P05", "aorta", p05a);
  check_copied(&t, "P05", "radial", p05r);
  check_copied(&t, "P06", "aorta", p06);
  check_copied(&t, "P07", "aorta", p07);
  assert_close(num(&t, "P01", "aorta", "aix75_pct"), 12.8, 1e-12);
  assert_close(num(&t, "P05", "radial", "aix75_pct"), -5, 1e-12);
  /* (hi - lo) / u_c by hand */
  assert_close(num(&t, "P01", "aorta", "u_c_ci95_rel_width"), 0.2 / 0.5, 1e-9);
  assert_close(num(&t, "P02", "aorta", "u_c_ci95_rel_width"), 0.11 / 0.3, 1e-9);
  assert_close(num(&t, "P05", "aorta", "u_c_ci95_rel_width"), 0.25 / 0.7, 1e-9);
  assert_close(num(&t, "P05", "radial", "u_c_ci95_rel_width"), 1.0 / 0.9, 1e-9);
  assert_close(num(&t, "P06", "aorta", "u_c_ci95_rel_width"), 0.1 / 0.4, 1e-9);
  assert_close(num(&t, "P07", "aorta", "u_c_ci95_rel_width"), 0.11 / 0.6, 1e-9);
  assert_true(isnan(num(&t, "P03", "aorta", "u_c_ci95_rel_width")));
  const char *q[8][5] = {
      {"P01", "aorta", "ok", "", "profile"},
      {"P02", "aorta", "poor", "rmse 1.5 mmHg > 1 mmHg", "wald"},
      {"P03", "aorta", "failed", "failed: site aorta: flat line", ""},
      {"P04", "", "failed", "error: p04.csv:3: bad cell", ""},
      {"P05", "aorta", "ok", "", "profile"},
      {"P05", "radial", "poor", "dense-grid deviation 2.5 mmHg > 2 mmHg; CI width/u_c 1.11 > 1", "profile"},
      {"P06", "aorta", "poor", "not converged", "profile"},
      {"P07", "aorta", "ok", "", "profile"}};
  const char *status[8] = {"ok", "ok", "failed", "error", "ok", "ok", "not_converged", "ok"};
  for (int k = 0; k < 8; k++) {
    assert_string_equal(cell(&t, q[k][0], q[k][1], "quality"), q[k][2]);
    assert_string_equal(cell(&t, q[k][0], q[k][1], "quality_reason"), q[k][3]);
    assert_string_equal(cell(&t, q[k][0], q[k][1], "u_c_ci95_method"), q[k][4]);
    assert_string_equal(cell(&t, q[k][0], q[k][1], "fit_status"), status[k]);
  }
  /* u_c's 95% set and its verdict are copied through */
  assert_string_equal(cell(&t, "P05", "radial", "u_c_ci95_set_m_s"), "0.5..1.5");
  assert_string_equal(cell(&t, "P05", "radial", "u_c_identifiability"), "identified");
  assert_string_equal(cell(&t, "P03", "aorta", "u_c_identifiability"), "");
  /* in summary order, P05's sites in column order */
  assert_string_equal(t.cell[5][0], "P05");
  assert_string_equal(t.cell[5][2], "aorta");
  assert_string_equal(t.cell[6][2], "radial");
  /* cohort: aorta ok u_c = {0.5, 0.7, 0.6}: quantiles 0.55, 0.6, 0.65 (numpy) */
  assert_non_null(strstr(r.out, "index: 7 patients, 8 rows: 3 ok (37.5%), 3 poor (37.5%), 2 failed (25.0%)"));
  assert_non_null(strstr(r.out, "site aorta: 6 rows (3 ok, 2 poor, 1 failed); u_c of the 3 ok: "
                                "median 0.6 m/s, IQR 0.55 to 0.65 m/s (0.1 m/s)"));
  assert_non_null(strstr(r.out, "site radial: 1 rows (0 ok, 1 poor, 0 failed); no ok u_c\n"));
  table_free(&t);
  pf_run_free(&r);
}

/* The cohort object of index JSON (parsed), and its site i. */
static const struct pf_json *site_of(const struct pf_json *doc, size_t i) {
  return pf_json_at(pf_json_get(pf_json_get(doc, "cohort"), "sites"), i);
}

static void test_index_json_form_and_limits_from_options(void **state) {
  (void)state;
  const char *dir = make_outdir(ROWS);
  char out[512];
  snprintf(out, sizeof out, "%s/u_c.json", dir);
  /* RMSE limit 2: P02 becomes ok; with poor rows counted too */
  struct pf_run r = pf_run_cli("index", dir, "-o", out, "--max-rmse-mmhg", "2", "--include-poor", NULL);
  assert_int_equal(r.status, 0);
  struct pf_json *doc = NULL;
  assert_int_equal(pf_json_read_file(out, &doc, NULL), PF_OK);
  const struct pf_json *rows = pf_json_get(doc, "rows"), *co = pf_json_get(doc, "cohort");
  assert_int_equal(pf_json_count(rows), 8);
  const struct pf_json *p02 = pf_json_at(rows, 1);
  assert_string_equal(pf_json_text(pf_json_get(p02, "id")), "P02");
  assert_string_equal(pf_json_text(pf_json_get(p02, "quality")), "ok");
  assert_close(pf_json_number(pf_json_get(p02, "u_c_m_s")), 0.3, 1e-12);
  assert_true(isnan(pf_json_number(pf_json_get(pf_json_at(rows, 3), "u_c_m_s")))); /* null */
  assert_close(pf_json_number(pf_json_get(pf_json_get(doc, "limits"), "max_rmse_mmHg")), 2, 0);
  assert_close(pf_json_number(pf_json_get(co, "n")), 8, 0);
  assert_close(pf_json_number(pf_json_get(co, "n_ok")), 4, 0);
  assert_close(pf_json_number(pf_json_get(co, "n_poor")), 2, 0);
  assert_close(pf_json_number(pf_json_get(co, "n_failed")), 2, 0);
  assert_close(pf_json_number(pf_json_get(co, "share_ok")), 0.5, 1e-15);
  assert_close(pf_json_number(pf_json_get(co, "share_failed")), 0.25, 1e-15);
  assert_string_equal(pf_json_text(pf_json_get(co, "u_c_over")), "ok+poor");
  /* aorta ok+poor u_c = {0.5, 0.3, 0.7, 0.4, 0.6}: quantiles 0.4, 0.5, 0.6 (numpy) */
  const struct pf_json *a = site_of(doc, 0), *rad = site_of(doc, 1);
  assert_string_equal(pf_json_text(pf_json_get(a, "site")), "aorta");
  assert_close(pf_json_number(pf_json_get(a, "u_c_n")), 5, 0);
  assert_close(pf_json_number(pf_json_get(a, "u_c_median_m_s")), 0.5, 1e-12);
  assert_close(pf_json_number(pf_json_get(a, "u_c_q1_m_s")), 0.4, 1e-12);
  assert_close(pf_json_number(pf_json_get(a, "u_c_q3_m_s")), 0.6, 1e-12);
  assert_close(pf_json_number(pf_json_get(a, "u_c_iqr_m_s")), 0.2, 1e-12);
  assert_close(pf_json_number(pf_json_get(a, "u_c_min_m_s")), 0.3, 0);
  assert_close(pf_json_number(pf_json_get(a, "u_c_max_m_s")), 0.7, 0);
  assert_close(pf_json_number(pf_json_get(a, "share_ok")), 4.0 / 6, 1e-15);
  assert_string_equal(pf_json_text(pf_json_get(rad, "site")), "radial");
  assert_close(pf_json_number(pf_json_get(rad, "u_c_median_m_s")), 0.9, 0); /* the one poor row */
  pf_json_free(doc);
  pf_run_free(&r);
  /* without --include-poor, the same limits: aorta ok = {0.5, 0.3, 0.7, 0.6}: 0.45, 0.55, 0.625 */
  struct pf_run s = pf_run_cli("index", dir, "-o", out, "--max-rmse-mmhg", "2", NULL);
  assert_int_equal(pf_json_read_file(out, &doc, NULL), PF_OK);
  a = site_of(doc, 0);
  assert_close(pf_json_number(pf_json_get(a, "u_c_median_m_s")), 0.55, 1e-12);
  assert_close(pf_json_number(pf_json_get(a, "u_c_q1_m_s")), 0.45, 1e-12);
  assert_close(pf_json_number(pf_json_get(a, "u_c_q3_m_s")), 0.625, 1e-12);
  assert_true(isnan(pf_json_number(pf_json_get(site_of(doc, 1), "u_c_median_m_s"))));
  pf_json_free(doc);
  pf_run_free(&s);
}

static void test_index_stdout_table_and_plot(void **state) {
  (void)state;
  const char *dir = make_outdir(ROWS);
  char png[512];
  snprintf(png, sizeof png, "%s/cohort.png", dir);
  struct pf_run r = pf_run_cli("index", dir, "-o", "-", "--plot", png, "--max-ci-rel-width", "2", NULL);
  assert_int_equal(r.status, 0);
  assert_true(strncmp(r.out, "id,patient_id,site,u_c_m_s,", 27) == 0);
  assert_non_null(strstr(r.out, "\nP05,P05,radial,0.9,0.2,0.5,1.5,profile,poor,dense-grid deviation 2.5 mmHg > 2 mmHg,"));
  assert_non_null(strstr(r.err, "index: 7 patients, 8 rows")); /* the summary moves to stderr */
  char *img = pf_test_read_file(png);
  assert_non_null(img);
  assert_true(memcmp(img, "\x89PNG", 4) == 0);
  free(img);
  pf_run_free(&r);
}

/* The fit's status flags: dense_grid (or periods_differ) makes a row poor
 * whatever the verdict; degenerate, unconfirmed and at_bound do not (the
 * global profile examines them for u_c); an unidentified u_c is poor. */
static void test_index_status_flags_and_verdict(void **state) {
  (void)state;
  const char *dir = make_outdir(
      "F01,f01.csv,flagged,,0.4,1.2,0.998,0.5,0.05,,,0.4,1.2,0.998,0.4,0.6,profile_global,120,80,40,95,60,20,12.8"
      NO_SITE ",900,0.2,f01,x,0.4..0.6,identified,,,dense_grid\n"
      "F02,f02.csv,flagged,,0.4,1.2,0.998,0.5,0.05,,,0.4,1.2,0.998,0.4,0.6,profile_global,120,80,40,95,60,20,12.8"
      NO_SITE ",900,0.2,f02,x,0.4..0.6,identified,,,degenerate;unconfirmed\n"
      "F03,f03.csv,ok,,0.4,1.2,0.998,9.9,0.05,,,0.4,1.2,0.998,0.9,10,profile_global,120,80,40,95,60,20,12.8"
      NO_SITE ",900,0.2,f03,x,0.9..10,bounded_below,,,\n");
  struct pf_run r = pf_run_cli("index", dir, NULL);
  assert_int_equal(r.status, 0);
  char p[512];
  snprintf(p, sizeof p, "%s/index.csv", dir);
  struct table t = {0};
  assert_int_equal(pf_csv_read(p, ',', 0, keep, &t, NULL), PF_OK);
  assert_string_equal(cell(&t, "F01", "aorta", "quality"), "poor");
  assert_string_equal(cell(&t, "F01", "aorta", "quality_reason"), "fit flagged dense_grid");
  assert_string_equal(cell(&t, "F02", "aorta", "quality"), "ok");
  assert_string_equal(cell(&t, "F03", "aorta", "quality"), "poor");
  assert_string_equal(cell(&t, "F03", "aorta", "quality_reason"), "u_c bounded_below, not identified");
  table_free(&t);
  pf_run_free(&r);
}

static void test_index_bad_input_writes_nothing(void **state) {
  (void)state;
  char p[512];
  /* a number cell that is not a number: the file and line are named */
  const char *dir = make_outdir(
      "P01,p01.csv,ok,,0.4,1.2,0.998,abc,0.05,,,0.4,1.2,0.998,0.4,0.6,profile,120,80,40,95,60,20,12.8"
      NO_SITE ",900,0.2,p01,x,,,,,\n");
  struct pf_run a = pf_run_cli("index", dir, NULL);
  assert_int_equal(a.status, 3);
  assert_non_null(strstr(a.err, "summary.csv:2: column aorta.u_c_m_s: 'abc' is not a number"));
  snprintf(p, sizeof p, "%s/index.csv", dir);
  assert_false(pf_test_exists(p));
  /* no summary at all */
  const char *empty = pf_test_temp_dir();
  struct pf_run b = pf_run_cli("index", empty, NULL);
  assert_int_equal(b.status, 3);
  assert_non_null(strstr(b.err, "summary.csv"));
  /* a CSV that is not a batch summary */
  snprintf(p, sizeof p, "%s/summary.csv", empty);
  FILE *f = fopen(p, "w");
  assert_non_null(f);
  fputs("t_s,p_mmHg\n0,80\n", f);
  fclose(f);
  struct pf_run c = pf_run_cli("index", empty, NULL);
  assert_int_equal(c.status, 3);
  assert_non_null(strstr(c.err, "not a pulsefit batch summary"));
  pf_run_free(&a), pf_run_free(&b), pf_run_free(&c);
}

/* A batch summary with the summary-export columns: A_pwa matched (P003,
 * 118/76 mmHg), B unmatched (empty patient_id and pressures). */
static const char EXPORT_SUMMARY[] =
    "id,patient_id,files,status,message,brachial_sbp_mmHg,brachial_dbp_mmHg,summary_match,"
    "aorta.u_c_m_s,aorta.rmse_mmHg,aorta.dense_max_dev_mmHg,aorta.u_c_ci95_lo_m_s,"
    "aorta.u_c_ci95_hi_m_s,aorta.sbp_mmHg,aorta.dbp_mmHg,stem\n"
    "A_pwa,P003,a_pwa.txt,ok,,118,76,s.txt:5,0.5,0.4,1.2,0.4,0.6,108,80,a_pwa\n"
    "B,,b.csv,ok,,,,none: no summary export,0.6,0.4,1.2,0.5,0.7,110,79,b\n";

/* Writes text as DIR/summary.csv of a fresh DIR. */
static const char *summary_dir(const char *text) {
  const char *dir = pf_test_temp_dir();
  char p[512];
  snprintf(p, sizeof p, "%s/summary.csv", dir);
  FILE *f = fopen(p, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
  return dir;
}

static void test_index_carries_patient_id_and_brachial_pressures(void **state) {
  (void)state;
  const char *dir = summary_dir(EXPORT_SUMMARY);
  struct pf_run r = pf_run_cli("index", dir, "-q", NULL);
  assert_int_equal(r.status, 0);
  char p[512];
  snprintf(p, sizeof p, "%s/index.csv", dir);
  struct table t = {0};
  assert_int_equal(pf_csv_read(p, ',', 0, keep, &t, NULL), PF_OK);
  assert_int_equal(t.n, 3);
  /* next to the recording's own SBP/DBP */
  int d = column(&t, "dbp_mmHg");
  assert_true(d > 0 && d + 2 < t.cols);
  assert_string_equal(t.cell[0][d - 1], "sbp_mmHg");
  assert_string_equal(t.cell[0][d + 1], "brachial_sbp_mmHg");
  assert_string_equal(t.cell[0][d + 2], "brachial_dbp_mmHg");
  assert_string_equal(cell(&t, "A_pwa", "aorta", "patient_id"), "P003");
  assert_close(num(&t, "A_pwa", "aorta", "brachial_sbp_mmHg"), 118, 1e-12);
  assert_close(num(&t, "A_pwa", "aorta", "brachial_dbp_mmHg"), 76, 1e-12);
  assert_close(num(&t, "A_pwa", "aorta", "sbp_mmHg"), 108, 1e-12);
  assert_string_equal(cell(&t, "B", "aorta", "patient_id"), "B"); /* empty: the id */
  assert_true(isnan(num(&t, "B", "aorta", "brachial_sbp_mmHg")));
  assert_close(num(&t, "B", "aorta", "dbp_mmHg"), 79, 1e-12);
  table_free(&t);
  /* JSON: the patient id as text, a missing pressure as null */
  snprintf(p, sizeof p, "%s/index.json", dir);
  struct pf_run j = pf_run_cli("index", dir, "-q", "-o", p, NULL);
  assert_int_equal(j.status, 0);
  struct pf_json *doc = NULL;
  assert_int_equal(pf_json_read_file(p, &doc, NULL), PF_OK);
  const struct pf_json *rows = pf_json_get(doc, "rows");
  assert_string_equal(pf_json_text(pf_json_get(pf_json_at(rows, 0), "patient_id")), "P003");
  assert_close(pf_json_number(pf_json_get(pf_json_at(rows, 0), "brachial_dbp_mmHg")), 76, 1e-12);
  assert_true(isnan(pf_json_number(pf_json_get(pf_json_at(rows, 1), "brachial_sbp_mmHg"))));
  pf_json_free(doc);
  /* a brachial cell that is not a number: file, line and column named */
  const char *bad = summary_dir(
      "id,patient_id,status,brachial_sbp_mmHg,aorta.rmse_mmHg\nA,P1,ok,high,0.4\n");
  struct pf_run b = pf_run_cli("index", bad, NULL);
  assert_int_equal(b.status, 3);
  assert_non_null(strstr(b.err, "summary.csv:2: column brachial_sbp_mmHg: 'high' is not a number"));
  pf_run_free(&r), pf_run_free(&j), pf_run_free(&b);
}

static void test_index_bad_command_lines_exit_2(void **state) {
  (void)state;
  const char *dir = make_outdir(ROWS);
  const char *bad[][4] = {{"index", NULL}, {"index", dir, "--format", "xml"},
                          {"index", dir, "--max-rmse-mmhg", "-1"}, {"index", dir, "--plot", "x.jpg"},
                          {"index", dir, "--max-ci-rel-width", "wide"}};
  for (size_t k = 0; k < sizeof bad / sizeof *bad; k++) {
    struct pf_run r = pf_run_cli(bad[k][0], bad[k][1], bad[k][2], bad[k][3], NULL);
    assert_int_equal(r.status, 2);
    assert_non_null(strstr(r.err, "pulsefit: error: "));
    pf_run_free(&r);
  }
  struct pf_run ok = pf_run_cli("index", dir, "--max-ci-rel-width", "inf", "-q", NULL);
  assert_int_equal(ok.status, 0);
  assert_string_equal(ok.out, "");
  pf_run_free(&ok);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_index_table_has_every_value_flag_and_reason),
      cmocka_unit_test(test_index_json_form_and_limits_from_options),
      cmocka_unit_test(test_index_stdout_table_and_plot),
      cmocka_unit_test(test_index_status_flags_and_verdict),
      cmocka_unit_test(test_index_bad_input_writes_nothing),
      cmocka_unit_test(test_index_carries_patient_id_and_brachial_pressures),
      cmocka_unit_test(test_index_bad_command_lines_exit_2),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
