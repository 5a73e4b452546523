/* test_batch.c: `pulsefit batch`: a folder of good, corrupt and flat
 * recordings gives a row per input in id order and exit 4; -j 1 and -j 2
 * give the same per-file outputs apart from time_s; --resume after kill -9
 * completes the run with nothing lost or duplicated; manifests and
 * ID_aortic/ID_radial pairs are fitted jointly; usage errors exit 2/3; a
 * SphygmoCor summary export gives each input its patient id and brachial
 * SBP/DBP (by the waveform header's id and date_time, else the id stem;
 * the last of repeat rows), a malformed one is reported and exits 4, and
 * --resume and --shard + merge carry the matched cells through the rows.
 * The good recordings are noise-free beats of the forward model (pulsefit
 * synth on fits/aorta.ini), so they need no reference values. */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "helpers.h"
#include "io/csvio.h"

#define AORTA "fits/aorta.ini"
#define PAIR "fits/pair.ini"
#define FAST "--starts", "2", "--no-profile", "--maxeval", "3000"

/* Writes a synthetic beat of PARAMS (site, duration) to path. */
static void synth(const char *params, const char *site, const char *dur, const char *path) {
  struct pf_run r = site ? pf_run_cli("synth", params, "--site", site, "--duration", dur, "-o", path, NULL)
                         : pf_run_cli("synth", params, "--duration", dur, "-o", path, NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
}

static void write_text(const char *path, const char *text) {
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

/* A folder with n good beats g0..g(n-1), a corrupt and a flat file. */
static const char *make_folder(int n_good, int bad) {
  const char *dir = pf_test_temp_dir();
  char path[256], dur[16];
  for (int i = 0; i < n_good; i++) {
    snprintf(path, sizeof path, "%s/g%d.csv", dir, i);
    snprintf(dur, sizeof dur, "%.3f", 0.78 + 0.01 * i);
    synth(AORTA, NULL, dur, path);
  }
  if (!bad) return dir;
  snprintf(path, sizeof path, "%s/corrupt.csv", dir);
  write_text(path, "t_s,p_mmHg\n0,80\nfoo,bar\n");
  snprintf(path, sizeof path, "%s/flat.csv", dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "t_s,p_mmHg\n");
  for (int i = 0; i < 103; i++) fprintf(f, "%.9g,80\n", i / 128.0);
  fclose(f);
  snprintf(path, sizeof path, "%s/README.md", dir);
  write_text(path, "not a recording\n");
  return dir;
}

/* Reads OUT/NAME into a string (must exist). */
static char *slurp(const char *out, const char *name) {
  char p[512];
  snprintf(p, sizeof p, "%s/%s", out, name);
  char *s = pf_test_read_file(p);
  if (s == NULL) fail_msg("missing %s", p);
  return s;
}

/* The text without time_s: a JSON text loses each line that names it, a
 * CSV text the column that its header names so. */
static char *without_time(const char *text) {
  char *out = malloc(strlen(text) + 1), *o = out;
  assert_non_null(out);
  int col = -1;
  const char *h = strstr(text, "time_s"), *nl0 = strchr(text, '\n');
  if (text[0] != '{' && h != NULL && (nl0 == NULL || h < nl0)) {
    col = 0;
    for (const char *c = text; c < h; c++) col += *c == ',';
  }
  for (const char *line = text; *line;) {
    const char *nl = strchr(line, '\n');
    size_t len = nl ? (size_t)(nl - line + 1) : strlen(line);
    char *copy = strndup(line, len);
    assert_non_null(copy);
    int named = strstr(copy, "time_s") != NULL;
    free(copy);
    if (col < 0 && named) { line += len; continue; }
    int f = 0, in_q = 0;
    for (size_t i = 0; i < len; i++) {
      if (line[i] == '"') in_q = !in_q;
      if (line[i] == ',' && !in_q) f++;
      if (col < 0 || f != col) *o++ = line[i];
    }
    line += len;
  }
  *o = '\0';
  return out;
}

/* The line of text starting at p (a copy). */
static char *line_at(const char *p) {
  const char *nl = strchr(p + 1, '\n');
  return strndup(p, nl ? (size_t)(nl - p) : strlen(p));
}

/* The number of lines of text. */
static int lines(const char *text) {
  int n = 0;
  for (const char *c = text; *c; c++) n += *c == '\n';
  return n;
}

static void test_batch_mixed_folder_rows_in_id_order_and_exit_4(void **state) {
  (void)state;
  const char *dir = make_folder(2, 1), *out = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, "-j", "2", NULL);
  assert_int_equal(r.status, 4);
  char *sum = slurp(out, "summary.csv");
  assert_int_equal(lines(sum), 5); /* header, corrupt, flat, g0, g1: no README */
  const char *c = strstr(sum, "\ncorrupt,"), *f = strstr(sum, "\nflat,");
  const char *g0 = strstr(sum, "\ng0,"), *g1 = strstr(sum, "\ng1,");
  assert_true(c && f && g0 && g1 && c < f && f < g0 && g0 < g1);
  assert_non_null(strstr(c, ",error,"));
  assert_non_null(strstr(c, "corrupt.csv:3:")); /* the line of the bad cell */
  assert_non_null(strstr(f, ",failed,"));
  for (int k = 0; k < 2; k++) {
    char *l = line_at(k ? g1 : g0);
    assert_null(strstr(l, ",error,"));
    assert_null(strstr(l, ",failed,"));
    free(l);
  }
  assert_non_null(strstr(sum, "aorta.u_c_m_s"));
  assert_non_null(strstr(sum, "aorta.u_c_stderr_m_s"));
  assert_non_null(strstr(sum, "aorta.u_c_ci95_lo_m_s"));
  const char *files[] = {"g0/g0.json", "g0/g0.ini", "g0/g0.residuals.csv", "g0/g0.png",
                         "g1/row.csv", "flat/flat.json", "corrupt/row.csv", "summary.json"};
  for (size_t i = 0; i < sizeof files / sizeof *files; i++) free(slurp(out, files[i]));
  char p[512];
  snprintf(p, sizeof p, "%s/corrupt/corrupt.json", out);
  assert_false(pf_test_exists(p));
  char *js = slurp(out, "summary.json");
  assert_non_null(strstr(js, "\"n_inputs\":\t4"));
  assert_non_null(strstr(js, "\"n_failed\":\t2"));
  assert_non_null(strstr(js, "\"tool_version\""));
  free(js);
  free(sum);
  pf_run_free(&r);
}

/* 1 when A/NAME and B/NAME have the same bytes. */
static int same_bytes(const char *a, const char *b, const char *name) {
  char pa[512], pb[512];
  snprintf(pa, sizeof pa, "%s/%s", a, name);
  snprintf(pb, sizeof pb, "%s/%s", b, name);
  FILE *fa = fopen(pa, "rb"), *fb = fopen(pb, "rb");
  int same = fa && fb, ca = 0, cb = 0;
  while (same && (ca = getc(fa)) == (cb = getc(fb)) && ca != EOF) {}
  same = same && ca == cb;
  if (fa) fclose(fa);
  if (fb) fclose(fb);
  return same;
}

/* Compares the per-file outputs of two runs apart from time_s. */
static void assert_same_outputs(const char *a, const char *b, const char *id) {
  const char *ext[] = {"json", "ini", "residuals.csv", "png"};
  for (int k = 0; k < 5; k++) {
    char name[128];
    if (k < 4) snprintf(name, sizeof name, "%s/%s.%s", id, id, ext[k]);
    else snprintf(name, sizeof name, "%s/row.csv", id);
    char *x = slurp(a, name), *y = slurp(b, name);
    if (k == 3) {
      free(x);
      free(y);
      assert_true(same_bytes(a, b, name));
      continue;
    } else {
      char *x2 = without_time(x), *y2 = without_time(y);
      assert_string_equal(x2, y2);
      free(x2);
      free(y2);
    }
    free(x);
    free(y);
  }
}

/* The progress line says what summary.csv says: a flagged fit (the demo
 * beat: degenerate, at a bound) was "ok" on the line and "flagged" in the
 * table. */
static void test_batch_progress_line_has_the_rows_status(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir();
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "cp datasets/pwdb_subj0244_aortic_root.csv '%s'/demo.csv", dir);
  assert_int_equal(system(cmd), 0);
  struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, "--no-profile", NULL);
  assert_int_equal(r.status, 0);
  char *sum = slurp(out, "summary.csv");
  const char *row = strstr(sum, "\ndemo,");
  assert_non_null(row);
  const char *status = strstr(row, ",flagged,") ? "flagged" : strstr(row, ",ok,") ? "ok" : NULL;
  assert_non_null(status);
  char want[64];
  snprintf(want, sizeof want, "batch: 1/1 demo: %s\n", status);
  assert_non_null(strstr(r.err, want));
  assert_string_equal(status, "flagged"); /* the case this test is about */
  free(sum);
  pf_run_free(&r);
}

static void test_batch_j1_and_j2_give_identical_outputs(void **state) {
  (void)state;
  const char *dir = make_folder(3, 1), *o1 = pf_test_temp_dir(), *o2 = pf_test_temp_dir();
  struct pf_run r1 = pf_run_cli("batch", dir, "--params", AORTA, "-o", o1, FAST, "-j", "1", NULL);
  struct pf_run r2 = pf_run_cli("batch", dir, "--params", AORTA, "-o", o2, FAST, "-j", "2", NULL);
  assert_int_equal(r1.status, 4);
  assert_int_equal(r2.status, 4);
  for (int i = 0; i < 3; i++) {
    char id[16];
    snprintf(id, sizeof id, "g%d", i);
    assert_same_outputs(o1, o2, id);
  }
  char *s1 = slurp(o1, "summary.csv"), *s2 = slurp(o2, "summary.csv");
  char *t1 = without_time(s1), *t2 = without_time(s2);
  assert_string_equal(t1, t2);
  free(s1), free(s2), free(t1), free(t2);
  pf_run_free(&r1);
  pf_run_free(&r2);
}

/* Starts the CLI in the background (stdout/stderr to /dev/null). */
static pid_t spawn(const char *const *argv) {
  pid_t pid = fork();
  if (pid == 0) {
    FILE *n = freopen("/dev/null", "w", stdout);
    n = freopen("/dev/null", "w", stderr);
    (void)n;
    execv(argv[0], (char *const *)argv);
    _exit(127);
  }
  return pid;
}

/* How many OUT/gI/row.csv exist. */
static int rows_done(const char *out, int n) {
  int k = 0;
  for (int i = 0; i < n; i++) {
    char p[512];
    snprintf(p, sizeof p, "%s/g%d/row.csv", out, i);
    k += pf_test_exists(p);
  }
  return k;
}

static void test_batch_resume_after_kill9_loses_and_duplicates_nothing(void **state) {
  (void)state;
  enum { N = 8 };
  const char *dir = make_folder(N, 0), *out = pf_test_temp_dir(), *ref = pf_test_temp_dir();
  const char *bin = getenv("PULSEFIT") ? getenv("PULSEFIT") : "build/pulsefit";
  const char *argv[] = {bin, "batch", dir, "--params", AORTA, "-o", out, FAST, "-j", "1", NULL};
  pid_t pid = spawn(argv);
  assert_true(pid > 0);
  struct timespec ms = {0, 2000000};
  for (int t = 0; t < 20000 && rows_done(out, N) == 0; t++) nanosleep(&ms, NULL);
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  int before = rows_done(out, N);
  assert_true(before >= 1);
  assert_true(before < N); /* killed mid-batch */
  struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, "-j", "2", "--resume", NULL);
  struct pf_run f = pf_run_cli("batch", dir, "--params", AORTA, "-o", ref, FAST, "-j", "1", NULL);
  assert_int_equal(r.status, f.status);
  assert_non_null(strstr(r.err, "up to date"));
  assert_int_equal(rows_done(out, N), N);
  char *s1 = slurp(out, "summary.csv"), *s2 = slurp(ref, "summary.csv");
  assert_int_equal(lines(s1), N + 1);
  char *t1 = without_time(s1), *t2 = without_time(s2);
  /* the runs differ only in OUTDIR, which no column names */
  assert_string_equal(t1, t2);
  free(s1), free(s2), free(t1), free(t2);
  pf_run_free(&r);
  pf_run_free(&f);
}

static void test_batch_changed_settings_refit_on_resume(void **state) {
  (void)state;
  const char *dir = make_folder(1, 0), *out = pf_test_temp_dir();
  struct pf_run a = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, NULL);
  struct pf_run b = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, "--seed", "2", "--resume", NULL);
  assert_null(strstr(b.err, "up to date"));
  struct pf_run c = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, "--seed", "2", "--resume", NULL);
  assert_non_null(strstr(c.err, "g0: up to date"));
  pf_run_free(&a);
  pf_run_free(&b);
  pf_run_free(&c);
}

static void test_batch_pairs_by_name_and_by_manifest(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir(), *out2 = pf_test_temp_dir();
  char a[256], rr[256], m[256];
  snprintf(a, sizeof a, "%s/p7_aortic.csv", dir);
  snprintf(rr, sizeof rr, "%s/p7_radial.csv", dir);
  synth(PAIR, "aorta", "0.8", a);
  synth(PAIR, "radial", "0.8", rr);
  /* without a pair file: two single fits and a note */
  struct pf_run s = pf_run_cli("batch", dir, "--params", AORTA, "-o", out2, FAST, NULL);
  assert_non_null(strstr(s.err, "--pair-params"));
  char *sum2 = slurp(out2, "summary.csv");
  assert_non_null(strstr(sum2, "\np7_aortic,"));
  assert_non_null(strstr(sum2, "\np7_radial,"));
  /* with it: one joint fit with both sites' u_c */
  struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "--pair-params", PAIR, "-o", out, FAST, NULL);
  char *sum = slurp(out, "summary.csv");
  assert_int_equal(lines(sum), 2);
  assert_non_null(strstr(sum, "\np7,"));
  assert_non_null(strstr(sum, "radial.u_c_m_s"));
  assert_non_null(strstr(sum, "aorta.u_c_m_s"));
  free(slurp(out, "p7/p7_aortic+p7_radial.json"));
  /* a manifest: the pair, one radial-only row; paths relative to it */
  snprintf(m, sizeof m, "%s/manifest.csv", dir);
  write_text(m, "id,aorta,radial\nP1,p7_aortic.csv,p7_radial.csv\nP2,,p7_radial.csv\n");
  const char *out3 = pf_test_temp_dir();
  struct pf_run t = pf_run_cli("batch", "--manifest", m, "--params", "fits/radial.ini",
                               "--pair-params", PAIR, "-o", out3, FAST, NULL);
  char *sum3 = slurp(out3, "summary.csv");
  assert_int_equal(lines(sum3), 3);
  const char *p1 = strstr(sum3, "\nP1,"), *p2 = strstr(sum3, "\nP2,");
  assert_true(p1 && p2 && p1 < p2);
  assert_non_null(strstr(p1, "p7_aortic.csv;"));
  free(slurp(out3, "P2/p7_radial.json"));
  free(sum), free(sum2), free(sum3);
  pf_run_free(&s);
  pf_run_free(&r);
  pf_run_free(&t);
}

static void test_batch_bad_command_lines_and_inputs(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir();
  struct pf_run a = pf_run_cli("batch", dir, "-o", out, NULL);
  assert_int_equal(a.status, 2);
  struct pf_run b = pf_run_cli("batch", dir, "--params", AORTA, NULL);
  assert_int_equal(b.status, 2);
  struct pf_run c = pf_run_cli("batch", dir, "--params", "/nonexistent.ini", "-o", out, NULL);
  assert_int_equal(c.status, 3);
  struct pf_run d = pf_run_cli("batch", "/nonexistent_dir", "--params", AORTA, "-o", out, NULL);
  assert_int_equal(d.status, 3);
  assert_non_null(strstr(d.err, "pulsefit: error: /nonexistent_dir: "));
  char m[256];
  snprintf(m, sizeof m, "%s/m.csv", dir);
  write_text(m, "id,aorta\n,x.csv\n");
  struct pf_run e = pf_run_cli("batch", "--manifest", m, "--params", AORTA, "-o", out, NULL);
  assert_int_equal(e.status, 3);
  assert_non_null(strstr(e.err, "m.csv:2:"));
  struct pf_run g = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, "-j", "0", NULL);
  assert_int_equal(g.status, 2);
  pf_run_free(&a), pf_run_free(&b), pf_run_free(&c), pf_run_free(&d), pf_run_free(&e),
      pf_run_free(&g);
}


/* ---- SphygmoCor summary exports -------------------------------------- */

/* The expected brachial SP/DP below are the values written into the
 * summary exports of these tests (invented numbers, no other source). */

/* Writes a SphygmoCor waveform export of the synthetic beat in csv_path
 * (time_s,pressure_mmHg): a header naming PATIENT_ID, DATETIME and the
 * rate over their values, a note, the column names, then the beat in all
 * four columns. */
static void write_pwa(const char *csv_path, const char *path, const char *patient,
                      const char *date_time) {
  FILE *in = fopen(csv_path, "r"), *out = fopen(path, "w");
  assert_non_null(in);
  assert_non_null(out);
  char line[256];
  double t[2] = {0, 0}, p;
  char *rows = calloc(1, 1 << 16);
  assert_non_null(rows);
  int n = 0;
  assert_non_null(fgets(line, sizeof line, in)); /* header */
  while (fgets(line, sizeof line, in)) {
    char *comma = strchr(line, ',');
    assert_non_null(comma);
    if (n < 2) t[n] = strtod(line, NULL);
    p = strtod(comma + 1, NULL);
    size_t len = strlen(rows);
    snprintf(rows + len, (1 << 16) - len, "%.10g\t%.10g\t%.10g\t%.10g\n", p, p, p, p);
    n++;
  }
  fprintf(out, "PATIENT_ID\tDATETIME\tSAMPLE_RATE\n%s\t%s\t%.10g\nsynthetic export for "
          "test_batch\nPeripheral Signal\tCentral Signal\tPeripheral Pulse\tCentral Pulse\n%s",
          patient, date_time, 1.0 / (t[1] - t[0]), rows);
  free(rows);
  fclose(in);
  fclose(out);
}

/* A study folder: P001.csv, P002_aortic.csv (two rows, the recording names
 * no date), visit_b_pwa.txt (its header names P003 and the date of the
 * first of P003's two rows), P004.csv (no row) and summary.txt (a row of
 * P009, who has no recording). */
static const char *make_study(void) {
  const char *dir = pf_test_temp_dir();
  char p[512], q[512];
  const char *names[] = {"P001.csv", "P002_aortic.csv", "P004.csv"};
  for (int i = 0; i < 3; i++) {
    snprintf(p, sizeof p, "%s/%s", dir, names[i]);
    synth(AORTA, NULL, i == 1 ? "0.81" : "0.8", p);
  }
  snprintf(p, sizeof p, "%s/P001.csv", dir);
  snprintf(q, sizeof q, "%s/visit_b_pwa.txt", dir);
  write_pwa(p, q, "P003", "2024-03-01 09:00");
  snprintf(p, sizeof p, "%s/summary.txt", dir);
  write_text(p, "PATIENT_ID\tDATETIME\tSP\tDP\tMP\tHR\tC_AGPH\n"
                "P001\t2024-01-02 10:00\t120\t80\t93\t75\t21\n"
                "P002\t2024-01-03 11:30\t135\t85\t102\t62\t30\n"
                "P002\t2024-02-03 11:30\t140\t90\t104\t64\t-4.5\n"
                "P003\t2024-03-01 09:00\t118\t76\t90\t70\t\n"
                "P003\t2024-04-01 09:00\t125\t79\t94\t71\t12\n"
                "P009\t2024-04-01 09:00\t111\t71\t84\t66\t9\n");
  return dir;
}

/* A CSV table read back (header first), up to 16 rows of 200 cells. */
struct table {
  int n, cols;            /* rows including the header; cells of the header */
  char *cell[16][200];    /* [row][col] */
};

static enum pf_status keep_cells(void *user, long line, size_t n, const char *const *f,
                                 struct pf_error *err) {
  (void)line, (void)err;
  struct table *t = user;
  assert_true(t->n < 16 && n <= 200);
  if (t->n == 0) t->cols = (int)n;
  assert_int_equal((int)n, t->cols);
  for (size_t i = 0; i < n; i++) t->cell[t->n][i] = strdup(f[i]);
  t->n++;
  return PF_OK;
}

static void read_table(const char *out, const char *name, struct table *t) {
  char p[512];
  snprintf(p, sizeof p, "%s/%s", out, name);
  *t = (struct table){0};
  assert_int_equal(pf_csv_read(p, ',', 0, keep_cells, t, NULL), PF_OK);
}

static void table_free(struct table *t) {
  for (int r = 0; r < t->n; r++)
    for (int c = 0; c < t->cols; c++) free(t->cell[r][c]);
}

/* The cell of column key in the row whose first cell is id. */
static const char *cell(const struct table *t, const char *id, const char *key) {
  int col = -1;
  for (int c = 0; c < t->cols; c++)
    if (strcmp(t->cell[0][c], key) == 0) col = c;
  if (col < 0) fail_msg("no column %s", key);
  for (int r = 1; r < t->n; r++)
    if (strcmp(t->cell[r][0], id) == 0) return t->cell[r][col];
  fail_msg("no row %s", id);
  return NULL;
}

/* The number in a cell, NaN when empty. */
static double num(const struct table *t, const char *id, const char *key) {
  const char *v = cell(t, id, key);
  return v[0] ? strtod(v, NULL) : NAN;
}

/* Checks id's patient id and brachial SP/DP (NaN: empty). */
static void check_match(const struct table *t, const char *id, const char *patient,
                        double sbp, double dbp) {
  assert_string_equal(cell(t, id, "patient_id"), patient);
  double got[2] = {num(t, id, "brachial_sbp_mmHg"), num(t, id, "brachial_dbp_mmHg")};
  double want[2] = {sbp, dbp};
  for (int k = 0; k < 2; k++)
    if (isnan(want[k])) assert_true(isnan(got[k]));
    else assert_close(got[k], want[k], 1e-12);
}

/* Checks id's summary-row date, SphygmoCor's own AIx (C_AGPH) and HR. */
static void check_sphygmocor(const struct table *t, const char *id, const char *date,
                             double aix, double hr) {
  assert_string_equal(cell(t, id, "summary_date_time"), date);
  double got[2] = {num(t, id, "summary_aix_pct"), num(t, id, "summary_hr_per_min")};
  double want[2] = {aix, hr};
  for (int k = 0; k < 2; k++)
    if (isnan(want[k])) assert_true(isnan(got[k]));
    else assert_close(got[k], want[k], 1e-12);
}

static void test_batch_summary_export_gives_patient_ids_and_brachial_pressures(void **state) {
  (void)state;
  const char *dir = make_study(), *out = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, NULL);
  assert_int_equal(r.status, 0);
  assert_null(strstr(r.err, "not merged")); /* the old warning is gone */
  /* one warning counts the rows without a recording: P009 only */
  assert_non_null(strstr(r.err, "1 summary-export rows are of patients without a recording: P009"));
  assert_non_null(strstr(r.err, "1 inputs have several summary rows"));
  struct table t;
  read_table(out, "summary.csv", &t);
  assert_int_equal(t.n, 5); /* 4 inputs: the export is read, not fitted */
  assert_string_equal(t.cell[0][0], "id");
  assert_string_equal(t.cell[0][1], "patient_id");
  check_match(&t, "P001", "P001", 120, 80);
  check_match(&t, "P002_aortic", "P002", 140, 90);   /* the id stem; the last row */
  check_match(&t, "visit_b_pwa", "P003", 118, 76);   /* the header's id and date */
  check_match(&t, "P004", "P004", NAN, NAN);         /* no row: empty, and why */
  assert_non_null(strstr(cell(&t, "P001", "summary_match"), "summary.txt:2"));
  assert_non_null(strstr(cell(&t, "P002_aortic", "summary_match"), "summary.txt:4 (last of 2 rows"));
  assert_non_null(strstr(cell(&t, "visit_b_pwa", "summary_match"), "summary.txt:5 (date_time"));
  assert_non_null(strstr(cell(&t, "P004", "summary_match"), "none: no summary row for patient P004"));
  check_sphygmocor(&t, "P001", "2024-01-02 10:00", 21, 75);
  check_sphygmocor(&t, "P002_aortic", "2024-02-03 11:30", -4.5, 64); /* the chosen row's */
  check_sphygmocor(&t, "visit_b_pwa", "2024-03-01 09:00", NAN, 70);  /* C_AGPH empty */
  check_sphygmocor(&t, "P004", "", NAN, NAN);
  table_free(&t);
  char *js = slurp(out, "summary.json");
  assert_non_null(strstr(js, "\"patient_id\":\t\"P003\""));
  assert_non_null(strstr(js, "\"brachial_sbp_mmHg\":\tnull"));
  assert_non_null(strstr(js, "\"brachial_sbp_mmHg\":\t118"));
  assert_non_null(strstr(js, "\"summary_exports_sha256\":\t\""));
  free(js);
  /* the index: the patient id and brachial pressures next to the recording's */
  struct pf_run x = pf_run_cli("index", out, NULL);
  assert_int_equal(x.status, 0);
  read_table(out, "index.csv", &t);
  assert_string_equal(t.cell[0][1], "patient_id");
  for (int c = 0; c + 3 < t.cols; c++)
    if (strcmp(t.cell[0][c], "dbp_mmHg") == 0) {
      assert_string_equal(t.cell[0][c + 1], "brachial_sbp_mmHg");
      assert_string_equal(t.cell[0][c + 2], "brachial_dbp_mmHg");
    }
  check_match(&t, "visit_b_pwa", "P003", 118, 76);
  check_match(&t, "P004", "P004", NAN, NAN);
  check_sphygmocor(&t, "P002_aortic", "2024-02-03 11:30", -4.5, 64);
  check_sphygmocor(&t, "visit_b_pwa", "2024-03-01 09:00", NAN, 70);
  assert_false(isnan(num(&t, "P004", "sbp_mmHg"))); /* the recording's own SBP stays */
  table_free(&t);
  pf_run_free(&x);
  pf_run_free(&r);
}

static void test_batch_pattern_keeps_the_export_and_resume_updates_the_rows(void **state) {
  (void)state;
  const char *dir = make_study(), *out = pf_test_temp_dir();
  /* the export summary.txt does not match the pattern: it is read anyway */
  struct pf_run a = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, "--pattern", "P00*", NULL);
  assert_int_equal(a.status, 0);
  struct table t;
  read_table(out, "summary.csv", &t);
  assert_int_equal(t.n, 4);
  check_match(&t, "P001", "P001", 120, 80);
  table_free(&t);
  /* a corrected export: --resume refits nothing but updates the row */
  char p[512];
  snprintf(p, sizeof p, "%s/summary.txt", dir);
  write_text(p, "PATIENT_ID\tDATETIME\tSP\tDP\nP001\t2024-01-02 10:00\t122\t81\n");
  struct pf_run b = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, "--pattern", "P00*",
                               "--resume", NULL);
  assert_int_equal(b.status, 0);
  assert_non_null(strstr(b.err, "P001: up to date"));
  assert_non_null(strstr(b.err, "P002_aortic: up to date"));
  read_table(out, "summary.csv", &t);
  check_match(&t, "P001", "P001", 122, 81);
  check_match(&t, "P002_aortic", "P002", NAN, NAN);
  table_free(&t);
  /* --no-summary: no export read */
  struct pf_run c = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, "--pattern", "P00*",
                               "--resume", "--no-summary", NULL);
  read_table(out, "summary.csv", &t);
  check_match(&t, "P001", "P001", NAN, NAN);
  assert_string_equal(cell(&t, "P001", "summary_match"), "none: no summary export");
  table_free(&t);
  pf_run_free(&a), pf_run_free(&b), pf_run_free(&c);
}

static void test_batch_malformed_and_conflicting_exports_are_reported(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir(), *out2 = pf_test_temp_dir();
  char p[512], m[512], a[512], b[512];
  snprintf(p, sizeof p, "%s/P001.csv", dir);
  synth(AORTA, NULL, "0.8", p);
  snprintf(p, sizeof p, "%s/bad_summary.txt", dir);
  write_text(p, "PATIENT_ID\tSP\tDP\nP001\t120\t80\nP002\tabc\t80\n");
  struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "-o", out, FAST, NULL);
  assert_int_equal(r.status, 4); /* every fit ok, but an export could not be read */
  assert_non_null(strstr(r.err, "pulsefit: error: "));
  assert_non_null(strstr(r.err, "bad_summary.txt:3: column SP: 'abc' is not a number"));
  struct table t;
  read_table(out, "summary.csv", &t);
  const char *status = cell(&t, "P001", "status"); /* converged; flagged: issue 12 §4 */
  assert_true(strcmp(status, "ok") == 0 || strcmp(status, "flagged") == 0);
  check_match(&t, "P001", "P001", NAN, NAN);
  assert_non_null(strstr(cell(&t, "P001", "summary_match"), "1 summary export could not be read"));
  table_free(&t);
  char *js = slurp(out, "summary.json");
  assert_non_null(strstr(js, "\"summary_exports_failed\":\t1"));
  free(js);
  /* a manifest with two --summary exports that disagree on one measurement */
  snprintf(m, sizeof m, "%s/m.csv", dir);
  write_text(m, "id,aorta\nS1,P001.csv\n");
  snprintf(a, sizeof a, "%s/a.tsv", out2);
  snprintf(b, sizeof b, "%s/b.tsv", out2);
  write_text(a, "PATIENT_ID\tDATETIME\tSP\tDP\nS1\t2024-01-02\t125\t80\n");
  write_text(b, "PATIENT_ID\tDATETIME\tSP\tDP\nS1\t2024-01-02\t120\t80\n");
  const char *out3 = pf_test_temp_dir();
  struct pf_run s = pf_run_cli("batch", "--manifest", m, "--summary", a, "--summary", b,
                               "--params", AORTA, "-o", out3, FAST, NULL);
  assert_int_equal(s.status, 0);
  assert_non_null(strstr(s.err, "summary exports disagree: patient S1 at 2024-01-02"));
  read_table(out3, "summary.csv", &t);
  check_match(&t, "S1", "S1", 120, 80); /* the last row, and said so */
  assert_non_null(strstr(cell(&t, "S1", "summary_match"), "b.tsv:2 (last of 2 rows"));
  table_free(&t);
  /* a --summary file that does not exist stops before any fit */
  struct pf_run u = pf_run_cli("batch", dir, "--summary", "/nonexistent.txt", "--params", AORTA,
                               "-o", out3, FAST, NULL);
  assert_int_equal(u.status, 3);
  assert_non_null(strstr(u.err, "/nonexistent.txt"));
  pf_run_free(&r), pf_run_free(&s), pf_run_free(&u);
}

static void test_batch_shards_merge_to_the_unsharded_summary_with_an_export(void **state) {
  (void)state;
  const char *dir = make_study(), *ref = pf_test_temp_dir(), *m = pf_test_temp_dir();
  struct pf_run u = pf_run_cli("batch", dir, "--params", AORTA, "-o", ref, FAST, NULL);
  assert_int_equal(u.status, 0);
  const char *sh[2] = {pf_test_temp_dir(), pf_test_temp_dir()};
  struct pf_run r[2];
  for (int k = 0; k < 2; k++) {
    r[k] = pf_run_cli("batch", dir, "--params", AORTA, "-o", sh[k], FAST, "--shard",
                      k ? "2/2" : "1/2", NULL);
    assert_int_equal(r[k].status, 0);
  }
  struct pf_run g = pf_run_cli("merge", sh[0], sh[1], "-o", m, NULL);
  assert_int_equal(g.status, 0);
  const char *names[] = {"summary.csv", "summary.json"};
  for (int i = 0; i < 2; i++) {
    char *x = slurp(ref, names[i]), *y = slurp(m, names[i]);
    char *x2 = without_time(x), *y2 = without_time(y);
    assert_string_equal(x2, y2);
    assert_non_null(strstr(x2, "P003"));
    free(x), free(y), free(x2), free(y2);
  }
  struct table t;
  read_table(m, "summary.csv", &t);
  check_match(&t, "visit_b_pwa", "P003", 118, 76);
  check_match(&t, "P002_aortic", "P002", 140, 90);
  table_free(&t);
  /* a shard made with another export is refused */
  char p[512];
  snprintf(p, sizeof p, "%s/summary.txt", dir);
  write_text(p, "PATIENT_ID\tSP\tDP\nP001\t100\t60\n");
  const char *other = pf_test_temp_dir(), *m2 = pf_test_temp_dir();
  struct pf_run o = pf_run_cli("batch", dir, "--params", AORTA, "-o", other, FAST, "--shard", "2/2", NULL);
  struct pf_run h = pf_run_cli("merge", sh[0], other, "-o", m2, NULL);
  assert_int_equal(h.status, 3);
  assert_non_null(strstr(h.err, "summary_exports_sha256"));
  pf_run_free(&u), pf_run_free(&r[0]), pf_run_free(&r[1]), pf_run_free(&g), pf_run_free(&o),
      pf_run_free(&h);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_batch_mixed_folder_rows_in_id_order_and_exit_4),
      cmocka_unit_test(test_batch_progress_line_has_the_rows_status),
      cmocka_unit_test(test_batch_j1_and_j2_give_identical_outputs),
      cmocka_unit_test(test_batch_resume_after_kill9_loses_and_duplicates_nothing),
      cmocka_unit_test(test_batch_changed_settings_refit_on_resume),
      cmocka_unit_test(test_batch_pairs_by_name_and_by_manifest),
      cmocka_unit_test(test_batch_bad_command_lines_and_inputs),
      cmocka_unit_test(test_batch_summary_export_gives_patient_ids_and_brachial_pressures),
      cmocka_unit_test(test_batch_pattern_keeps_the_export_and_resume_updates_the_rows),
      cmocka_unit_test(test_batch_malformed_and_conflicting_exports_are_reported),
      cmocka_unit_test(test_batch_shards_merge_to_the_unsharded_summary_with_an_export),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
