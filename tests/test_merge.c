/* test_merge.c: `pulsefit batch --shard K/N` and `pulsefit merge`: the N
 * shards split the inputs without overlap by their path relative to DIR
 * (not by DIR's name); merging them gives the summary.csv, summary.json and
 * per-id files of one unsharded run, byte for byte apart from time_s;
 * merge refuses outputs that do not belong together. The good recordings
 * are noise-free beats of the forward model (pulsefit synth), so no
 * reference values are needed; the unsharded run is the reference. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

#define AORTA "fits/aorta.ini"
#define FAST "--starts", "2", "--no-profile", "--maxeval", "3000"

static void write_text(const char *path, const char *text) {
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

/* dir/sub: n_good synthetic beats gK.csv, then n_bad corrupt files bK.csv. */
static void fill_folder(const char *dir, int n_good, int n_bad) {
  char path[512], dur[16];
  for (int i = 0; i < n_good; i++) {
    snprintf(path, sizeof path, "%s/g%d.csv", dir, i);
    snprintf(dur, sizeof dur, "%.3f", 0.78 + 0.01 * i);
    struct pf_run r = pf_run_cli("synth", AORTA, "--duration", dur, "-o", path, NULL);
    assert_int_equal(r.status, 0);
    pf_run_free(&r);
  }
  for (int i = 0; i < n_bad; i++) {
    snprintf(path, sizeof path, "%s/b%02d.csv", dir, i);
    write_text(path, "t_s,p_mmHg\n0,80\nfoo,bar\n");
  }
}

/* Reads OUT/NAME (must exist). */
static char *slurp(const char *out, const char *name) {
  char p[512];
  snprintf(p, sizeof p, "%s/%s", out, name);
  char *s = pf_test_read_file(p);
  if (s == NULL) fail_msg("missing %s", p);
  return s;
}

/* The text without time_s: a JSON text loses each line naming it, a CSV
 * text (header first) the column its header names so. */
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
    if (col < 0 && named) {
      line += len;
      continue;
    }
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

/* A/NAME and B/NAME are equal apart from time_s (bytes when raw). */
static void assert_same(const char *a, const char *b, const char *name, int raw) {
  char *x = slurp(a, name), *y = slurp(b, name);
  if (raw) {
    char pa[512], pb[512];
    snprintf(pa, sizeof pa, "%s/%s", a, name);
    snprintf(pb, sizeof pb, "%s/%s", b, name);
    char cmd[1100];
    snprintf(cmd, sizeof cmd, "cmp -s '%s' '%s'", pa, pb);
    assert_int_equal(system(cmd), 0);
  } else {
    char *x2 = without_time(x), *y2 = without_time(y);
    assert_string_equal(x2, y2);
    free(x2);
    free(y2);
  }
  free(x);
  free(y);
}

/* The ids of OUT/summary.csv as one string "id1 id2 ..." (no header). */
static char *ids_of(const char *out) {
  char *s = slurp(out, "summary.csv"), *ids = calloc(strlen(s) + 1, 1);
  assert_non_null(ids);
  const char *line = strchr(s, '\n');
  while (line && line[1]) {
    line++;
    size_t n = strcspn(line, ",\n");
    strncat(ids, line, n);
    strcat(ids, " ");
    line = strchr(line, '\n');
  }
  free(s);
  return ids;
}

static void test_merge_of_three_shards_equals_the_unsharded_run(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *ref = pf_test_temp_dir(), *m = pf_test_temp_dir();
  fill_folder(dir, 6, 2);
  char flat[512];
  snprintf(flat, sizeof flat, "%s/flat.csv", dir);
  FILE *f = fopen(flat, "w");
  assert_non_null(f);
  fprintf(f, "t_s,p_mmHg\n");
  for (int i = 0; i < 103; i++) fprintf(f, "%.9g,80\n", i / 128.0);
  fclose(f);
  struct pf_run u = pf_run_cli("batch", dir, "--params", AORTA, "-o", ref, FAST, "-j", "2", NULL);
  assert_int_equal(u.status, 4);
  const char *sh[3];
  char spec[3][16], *ids[3];
  size_t total = 0;
  int nonempty = 0;
  for (int k = 0; k < 3; k++) {
    sh[k] = pf_test_temp_dir();
    snprintf(spec[k], sizeof spec[k], "%d/3", k + 1);
    struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "-o", sh[k], FAST, "--shard", spec[k], NULL);
    assert_true(r.status == 0 || r.status == 4);
    char *js = slurp(sh[k], "summary.json"), want[32];
    snprintf(want, sizeof want, "\"shard\":\t\"%s\"", spec[k]);
    assert_non_null(strstr(js, want));
    free(js);
    ids[k] = ids_of(sh[k]);
    for (const char *c = ids[k]; *c; c++) total += *c == ' ';
    nonempty += ids[k][0] != '\0';
    pf_run_free(&r);
  }
  /* disjoint and complete: 9 inputs in all, none in two shards */
  assert_int_equal(total, 9);
  assert_true(nonempty >= 2);
  for (int k = 0; k < 3; k++)
    for (const char *id = ids[k]; *id;) {
      size_t n = strcspn(id, " ");
      char word[64];
      snprintf(word, sizeof word, " %.*s ", (int)n, id);
      for (int j = 0; j < 3; j++) {
        char pad[1024];
        snprintf(pad, sizeof pad, " %s", ids[j]);
        assert_int_equal(strstr(pad, word) != NULL, j == k);
      }
      id += n + 1;
    }
  struct pf_run r = pf_run_cli("merge", sh[2], sh[0], sh[1], "-o", m, NULL);
  assert_int_equal(r.status, 4); /* as the unsharded run: some inputs failed */
  assert_non_null(strstr(r.out, "merge: 3 outputs, 9 inputs, 3 failed"));
  assert_same(ref, m, "summary.csv", 0);
  assert_same(ref, m, "summary.json", 0);
  const char *ext[] = {"json", "ini", "residuals.csv"};
  for (int i = 0; i < 6; i++) {
    char name[64];
    for (int e = 0; e < 3; e++) {
      snprintf(name, sizeof name, "g%d/g%d.%s", i, i, ext[e]);
      assert_same(ref, m, name, 0);
    }
    snprintf(name, sizeof name, "g%d/row.csv", i);
    assert_same(ref, m, name, 0);
    snprintf(name, sizeof name, "g%d/g%d.png", i, i);
    assert_same(ref, m, name, 1);
  }
  assert_same(ref, m, "b00/row.csv", 0);
  assert_same(ref, m, "flat/flat.json", 0);
  for (int k = 0; k < 3; k++) free(ids[k]);
  pf_run_free(&u);
  pf_run_free(&r);
}

static void test_shards_depend_on_the_relative_path_not_on_dir(void **state) {
  (void)state;
  const char *a = pf_test_temp_dir(), *b = pf_test_temp_dir();
  fill_folder(a, 0, 12);
  char nested[512], cmd[1200];
  snprintf(nested, sizeof nested, "%s/elsewhere/named/otherwise", b);
  snprintf(cmd, sizeof cmd, "mkdir -p %s && cp %s/*.csv %s/", nested, a, nested);
  assert_int_equal(system(cmd), 0);
  size_t total = 0;
  for (int k = 1; k <= 3; k++) {
    char spec[16];
    snprintf(spec, sizeof spec, "%d/3", k);
    const char *o1 = pf_test_temp_dir(), *o2 = pf_test_temp_dir();
    struct pf_run r1 = pf_run_cli("batch", a, "--params", AORTA, "-o", o1, "--shard", spec, "-q", NULL);
    struct pf_run r2 = pf_run_cli("batch", nested, "--params", AORTA, "-o", o2, "--shard", spec, "-q", NULL);
    char *i1 = ids_of(o1), *i2 = ids_of(o2);
    assert_string_equal(i1, i2);
    for (const char *c = i1; *c; c++) total += *c == ' ';
    free(i1), free(i2);
    pf_run_free(&r1), pf_run_free(&r2);
  }
  assert_int_equal(total, 12);
}

/* Three shards of 12 corrupt files (fast: every row is an error). */
static void make_shards(const char *dir, const char *sh[3], const char *seed) {
  for (int k = 0; k < 3; k++) {
    char spec[16];
    snprintf(spec, sizeof spec, "%d/3", k + 1);
    sh[k] = pf_test_temp_dir();
    struct pf_run r = pf_run_cli("batch", dir, "--params", AORTA, "-o", sh[k], "--shard", spec,
                                 "--seed", seed, "-q", NULL);
    assert_int_equal(r.status, 4);
    pf_run_free(&r);
  }
}

static void test_merge_refuses_outputs_that_do_not_belong_together(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *sh[3], *other[3], *m = pf_test_temp_dir();
  fill_folder(dir, 0, 12);
  make_shards(dir, sh, "1");
  make_shards(dir, other, "2");
  struct pf_run a = pf_run_cli("merge", sh[0], other[1], sh[2], "-o", m, NULL);
  assert_int_equal(a.status, 3);
  assert_non_null(strstr(a.err, "settings_sha256 differs"));
  struct pf_run b = pf_run_cli("merge", sh[0], sh[1], "-o", m, NULL);
  assert_int_equal(b.status, 3);
  assert_non_null(strstr(b.err, "2 of 3 shards given"));
  struct pf_run c = pf_run_cli("merge", sh[0], sh[1], sh[1], "-o", m, NULL);
  assert_int_equal(c.status, 3);
  assert_non_null(strstr(c.err, "shard 2/3 is also"));
  struct pf_run d = pf_run_cli("merge", sh[0], dir, "-o", m, NULL); /* no summary.json */
  assert_int_equal(d.status, 3);
  struct pf_run e = pf_run_cli("merge", sh[0], sh[1], "-o", sh[1], NULL);
  assert_int_equal(e.status, 2);
  struct pf_run g = pf_run_cli("merge", sh[0], NULL);
  assert_int_equal(g.status, 2);
  char p[512];
  snprintf(p, sizeof p, "%s/summary.csv", m);
  assert_false(pf_test_exists(p)); /* nothing merged by the refusals */
  /* --partial merges what is there */
  struct pf_run h = pf_run_cli("merge", sh[0], sh[1], "-o", m, "--partial", NULL);
  assert_int_equal(h.status, 4);
  assert_true(pf_test_exists(p));
  pf_run_free(&a), pf_run_free(&b), pf_run_free(&c), pf_run_free(&d), pf_run_free(&e),
      pf_run_free(&g), pf_run_free(&h);
}

static void test_merge_move_renames_the_id_directories(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *sh[3], *m = pf_test_temp_dir(), *ref = pf_test_temp_dir();
  fill_folder(dir, 0, 12);
  make_shards(dir, sh, "1");
  struct pf_run u = pf_run_cli("batch", dir, "--params", AORTA, "-o", ref, "-q", NULL);
  char *ids = ids_of(sh[0]);
  assert_true(ids[0] != '\0');
  char first[64], p[600];
  snprintf(first, sizeof first, "%.*s", (int)strcspn(ids, " "), ids);
  struct pf_run r = pf_run_cli("merge", sh[0], sh[1], sh[2], "-o", m, "--move", "-q", NULL);
  assert_int_equal(r.status, 4);
  assert_string_equal(r.out, "");
  snprintf(p, sizeof p, "%s/%s/row.csv", sh[0], first);
  assert_false(pf_test_exists(p));
  snprintf(p, sizeof p, "%s/%s/row.csv", m, first);
  assert_true(pf_test_exists(p));
  assert_same(ref, m, "summary.csv", 0);
  free(ids);
  pf_run_free(&u);
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_merge_of_three_shards_equals_the_unsharded_run),
      cmocka_unit_test(test_shards_depend_on_the_relative_path_not_on_dir),
      cmocka_unit_test(test_merge_refuses_outputs_that_do_not_belong_together),
      cmocka_unit_test(test_merge_move_renames_the_id_directories),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
