/* test_wfdb.c: PhysioNet WFDB records as PhysioNet ships them (issue 14,
 * section 3), against the values the WFDB C library's rdsamp wrote for the
 * same files (../shared/datasets/raw/physionet-wfdb-peer/target-output/):
 * every binary format of the binformats record, format 212 with an odd
 * sample count, multi-segment records through their master header with
 * --from/--to, gaps and absent segment files; and the header checks of
 * issue 15 (reproducers in ../shared/repro/wfdb-*). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "helpers.h"
#include "input/readers.h"
#include "input/series.h"
#include "pulsefit/waveform.h"

static const char *peer(const char *name) {
  static char buf[4][1024];
  static int k;
  k = (k + 1) % 4;
  snprintf(buf[k], sizeof buf[k], "%s/datasets/raw/physionet-wfdb-peer/%s",
           pf_test_shared_dir(), name);
  return buf[k];
}

static void need_shared(void) {
  if (!pf_test_exists(peer("binformats.hea"))) {
    print_message("skipped: ../shared/datasets/raw/physionet-wfdb-peer is not here\n");
    skip();
  }
}

/* Every format of binformats (one signal each, 499 samples) equals
 * rdsamp's digital output, record-1f.gz (one column per signal). */
static void test_every_binformats_format_equals_rdsamp(void **state) {
  (void)state;
  need_shared();
  char cmd[1200];
  snprintf(cmd, sizeof cmd, "gzip -dc '%s'", peer("target-output/record-1f.gz"));
  FILE *p = popen(cmd, "r");
  assert_non_null(p);
  static long want[499][10];
  int rows = 0;
  while (rows < 499) {
    int got = 0;
    for (int c = 0; c < 10; c++) got += fscanf(p, "%ld", &want[rows][c]);
    if (got != 10) break;
    rows++;
  }
  pclose(p);
  assert_int_equal(rows, 499);
  static const char *const fmt[10] = {"8", "16", "61", "80", "160", "212", "310", "311", "24", "32"};
  for (int c = 0; c < 10; c++) {
    struct pf_series s = {0};
    struct pf_error err = {0};
    char sig[8];
    snprintf(sig, sizeof sig, "%d", c); /* --signal NUMBER, 0-based */
    struct pf_read_opts o = {.signal = sig};
    enum pf_status st = pf_wfdb_read_digital(peer("binformats.hea"), &o, &s, &err);
    if (st != PF_OK) print_error("format %s: %s\n", fmt[c], err.msg);
    assert_int_equal(st, PF_OK);
    assert_int_equal(s.n, 499);
    int bad = 0;
    for (int i = 0; i < rows; i++)
      if ((long)s.p_mmhg[i] != want[i][c]) {
        if (bad++ < 3) print_error("format %s sample %d: %.0f, rdsamp %ld\n", fmt[c], i,
                                   s.p_mmhg[i], want[i][c]);
      }
    assert_int_equal(bad, 0);
    pf_series_clear(&s);
  }
}

/* 100_3chan: three signals in format 212, 2997 samples (odd): the file
 * ends in a 2-byte tail holding the last sample. rdsamp's physical values
 * (record-2c, mV with 8 decimals) = (digital - 1024) / 200. */
static void test_format_212_odd_tail_equals_rdsamp(void **state) {
  (void)state;
  need_shared();
  FILE *f = fopen(peer("target-output/record-2c"), "r");
  assert_non_null(f);
  static double want[999][3];
  int rows = 0;
  while (rows < 999 && fscanf(f, "%lf %lf %lf", &want[rows][0], &want[rows][1],
                              &want[rows][2]) == 3)
    rows++;
  fclose(f);
  assert_int_equal(rows, 999);
  for (int c = 0; c < 3; c++) {
    struct pf_series s = {0};
    struct pf_error err = {0};
    char sig[8];
    snprintf(sig, sizeof sig, "%d", c);
    struct pf_read_opts o = {.signal = sig};
    enum pf_status st = pf_wfdb_read_digital(peer("100_3chan.hea"), &o, &s, &err);
    if (st != PF_OK) print_error("%s\n", err.msg);
    assert_int_equal(st, PF_OK);
    assert_int_equal(s.n, 999);
    for (int i = 0; i < rows; i++) assert_near((s.p_mmhg[i] - 1024) / 200, want[i][c], 5e-9);
    pf_series_clear(&s);
  }
}

/* The MIMIC 041s record (two fixed-layout segments of 8 s) through its
 * master header: the whole 16 s, and a window across the boundary equal
 * to the same samples of the two segment records. */
static void test_multi_segment_fixed_layout_through_the_master_header(void **state) {
  (void)state;
  char m[1024], s1[1024], s2[1024];
  snprintf(m, sizeof m, "%s/datasets/raw/physionet-mimicdb/041s.hea", pf_test_shared_dir());
  snprintf(s1, sizeof s1, "%s/datasets/raw/physionet-mimicdb/041s01.hea", pf_test_shared_dir());
  snprintf(s2, sizeof s2, "%s/datasets/raw/physionet-mimicdb/041s02.hea", pf_test_shared_dir());
  if (!pf_test_exists(m)) skip();
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  struct pf_recording *all = NULL, *a = NULL, *b = NULL, *w = NULL;
  struct pf_error err = {0};
  assert_int_equal(pf_recording_read(m, &o, &all, NULL, &err), PF_OK);
  assert_int_equal(all->n, 2000);
  assert_int_equal(pf_recording_read(s1, &o, &a, NULL, &err), PF_OK);
  assert_int_equal(pf_recording_read(s2, &o, &b, NULL, &err), PF_OK);
  for (size_t i = 0; i < 1000; i++) {
    assert_close(all->p_mmhg[i], a->p_mmhg[i], 0);
    assert_close(all->p_mmhg[1000 + i], b->p_mmhg[i], 0);
  }
  o.from_s = 6;
  o.to_s = 10;
  assert_int_equal(pf_recording_read(m, &o, &w, NULL, &err), PF_OK);
  assert_int_equal(w->n, 501); /* 6.000 .. 10.000 s, both ends */
  assert_close(w->t0_s, 6, 1e-12);
  for (size_t i = 0; i < w->n; i++) assert_close(w->p_mmhg[i], all->p_mmhg[750 + i], 0);
  pf_recording_free(all);
  pf_recording_free(a);
  pf_recording_free(b);
  pf_recording_free(w);
}

/* The MIMIC-III record p000878 (variable layout, 36 segments of which only
 * 0001 and 0002 are here): segments outside the window are never opened, a
 * '~' gap or a segment without the signal is refused by time, and the
 * digital values of a window equal those of the segment record. */
static void test_multi_segment_variable_layout_gaps_and_absent_files(void **state) {
  (void)state;
  need_shared();
  const char *m = peer("multi-segment/p000878/p000878-2137-10-26-16-57.hea");
  struct pf_run r = pf_run_cli("inspect", m, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "the window includes a gap of the record (a '~' segment, "
                                "t = 0.000-30.000 s)"));
  pf_run_free(&r);
  r = pf_run_cli("inspect", m, "--from", "30", "--to", "40", NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "signal 'ABP' is not recorded in segment 3269321_0001"));
  pf_run_free(&r);
  /* PLETH over 0001 and 0002 (t = 30..60 s), whatever segments 0003-0032
   * are: equal to the two segment records */
  struct pf_series s = {0}, one = {0}, two = {0};
  struct pf_error err = {0};
  struct pf_read_opts o = {.signal = "PLETH"};
  assert_int_equal(pf_wfdb_read_digital(peer("multi-segment/p000878/3269321_0001.hea"), &o,
                                        &one, &err), PF_OK);
  assert_int_equal(pf_wfdb_read_digital(peer("multi-segment/p000878/3269321_0002.hea"), &o,
                                        &two, &err), PF_OK);
  assert_int_equal(one.n, 2000);
  assert_int_equal(two.n, 1750);
  o.from_s = 30;
  o.to_s = 59.999;
  enum pf_status st = pf_wfdb_read_digital(m, &o, &s, &err);
  if (st != PF_OK) print_error("%s\n", err.msg);
  assert_int_equal(st, PF_OK);
  assert_int_equal(s.n, 3750);
  assert_close(s.t0_s, 30, 1e-12);
  for (size_t i = 0; i < 2000; i++) assert_close(s.p_mmhg[i], one.p_mmhg[i], 0);
  for (size_t i = 0; i < 1750; i++) assert_close(s.p_mmhg[2000 + i], two.p_mmhg[i], 0);
  pf_series_clear(&one);
  pf_series_clear(&two);
  pf_series_clear(&s);
  o.from_s = 50;
  o.to_s = 100; /* needs 0003, which is absent */
  assert_int_equal(pf_wfdb_read_digital(m, &o, &s, &err), PF_ERR_IO);
  assert_non_null(strstr(err.file, "3269321_0003.hea"));
  pf_series_clear(&s);
}

/* A header field that cannot be right is exit 3 naming it (issue 15 #1,
 * #3 and the smaller ones), never a NaN pressure or a silent default. */
static void test_bad_header_fields_are_named(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char dat[512];
  snprintf(dat, sizeof dat, "%s/f16.dat", dir);
  FILE *f = fopen(dat, "wb");
  assert_non_null(f);
  for (int i = 0; i < 400; i++) {
    int v = (int)(1600 + 800 * sin(i / 10.0));
    fputc(v & 0xff, f);
    fputc((v >> 8) & 0xff, f);
  }
  fclose(f);
  static const struct {
    const char *record, *signal, *want;
  } c[] = {
      {"r 1 125 400", "f16.dat 16 20/mmHg 16 nan 0 0 0 ABP", "bad ADC zero"},
      {"r 1 125 400", "f16.dat 16 1e-306/mmHg 16 0 0 0 0 ABP", "the gain or ADC zero field is wrong"},
      {"r 1 125 400", "f16.dat 16 20(99999999999999999999)/mmHg 16 0 0 0 0 ABP", "bad baseline"},
      {"r 1 125abc 400", "f16.dat 16 20/mmHg 16 0 0 0 0 ABP", "bad sampling frequency '125abc'"},
      {"r 1 125 400", "f16.dat 16x1500000000 20/mmHg 16 0 0 0 0 ABP", "bad samples per frame"},
      {"r 1 125 400", "f16.dat 16x4294967297 20/mmHg 16 0 0 0 0 ABP", "bad samples per frame"},
      {"r 1 125 400", "f16.dat 508 20/mmHg 16 0 0 0 0 ABP", "FLAC-compressed"},
      {"r 1 125 400", "f16.dat 999 20/mmHg 16 0 0 0 0 ABP", "format 999 is not supported"},
  };
  for (size_t i = 0; i < sizeof c / sizeof c[0]; i++) {
    char hea[512];
    snprintf(hea, sizeof hea, "%s/r.hea", dir);
    f = fopen(hea, "w");
    assert_non_null(f);
    fprintf(f, "%s\n%s\n", c[i].record, c[i].signal);
    fclose(f);
    struct pf_run r = pf_run_cli("inspect", hea, NULL);
    if (r.status != 3 || strstr(r.err, c[i].want) == NULL)
      print_error("case %zu: exit %d: %s", i, r.status, r.err);
    assert_int_equal(r.status, 3);
    assert_non_null(strstr(r.err, c[i].want));
    pf_run_free(&r);
  }
}

/* A header line of any length is one line (issue 15 #5): a 1,022-byte
 * comment with a record line glued to its end is a comment; a name over
 * 255 characters is refused, not cut (#4). */
static void test_long_lines_and_long_names(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char hea[512];
  snprintf(hea, sizeof hea, "%s/c.hea", dir);
  FILE *f = fopen(hea, "w");
  assert_non_null(f);
  fputc('#', f);
  for (int i = 0; i < 1022; i++) fputc('x', f);
  fputs("r 1 125 400\n", f);
  fclose(f);
  struct pf_run r = pf_run_cli("inspect", hea, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "no record line"));
  pf_run_free(&r);
  f = fopen(hea, "w");
  assert_non_null(f);
  fputs("r 1 125 400\n", f);
  for (int i = 0; i < 300; i++) fputc('a', f);
  fputs(".dat 16 20/mmHg 16 0 0 0 0 ABP\n", f);
  fclose(f);
  r = pf_run_cli("inspect", hea, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "bad file name (longer than 255 characters)"));
  pf_run_free(&r);
}

/* A .dat or .hea that is a FIFO is refused before it is opened (issue 15
 * #2): no hang. */
static void test_fifo_is_refused_without_opening(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char hea[512], fifo[512];
  snprintf(fifo, sizeof fifo, "%s/fifo.dat", dir);
  assert_int_equal(mkfifo(fifo, 0600), 0);
  snprintf(hea, sizeof hea, "%s/s.hea", dir);
  FILE *f = fopen(hea, "w");
  assert_non_null(f);
  fputs("s 1 125 400\nfifo.dat 16 20/mmHg 16 0 0 0 0 ABP\n", f);
  fclose(f);
  struct pf_run r = pf_run_cli("inspect", hea, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "fifo.dat: not a regular file"));
  pf_run_free(&r);
  snprintf(fifo, sizeof fifo, "%s/x.hea", dir);
  assert_int_equal(mkfifo(fifo, 0600), 0);
  r = pf_run_cli("inspect", fifo, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "x.hea: not a regular file"));
  pf_run_free(&r);
}

/* A header naming a data file outside its folder is read on its own, and
 * refused inside a batch folder like a manifest's ../ (issue 15). */
static void test_a_header_pointing_outside_is_refused_in_a_batch(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *out = pf_test_temp_dir();
  char sub[512], hea[600], dat[600];
  snprintf(sub, sizeof sub, "%s/study", dir);
  assert_int_equal(mkdir(sub, 0700), 0);
  snprintf(dat, sizeof dat, "%s/outside.dat", dir);
  FILE *f = fopen(dat, "wb");
  assert_non_null(f);
  for (int i = 0; i < 1000; i++) { /* 8 s of a 1 Hz pulse at 125 Hz */
    double t = i / 125.0, u = fmod(t, 1.0);
    int v = (int)(20 * (80 + 40 * exp(-0.5 * pow((u - 0.15) / 0.05, 2)) + 15 * exp(-u / 0.5)));
    fputc(v & 0xff, f);
    fputc((v >> 8) & 0xff, f);
  }
  fclose(f);
  snprintf(hea, sizeof hea, "%s/r.hea", sub);
  f = fopen(hea, "w");
  assert_non_null(f);
  fputs("r 1 125 1000\n../outside.dat 16 20/mmHg 16 0 0 0 0 ABP\n", f);
  fclose(f);
  struct pf_run r = pf_run_cli("inspect", hea, NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  r = pf_run_cli("batch", sub, "--params", "fits/aorta.ini", "-o", out, "--profile", "off", NULL);
  assert_int_equal(r.status, 4);
  assert_non_null(strstr(r.err, "data file '../outside.dat' is outside the header's folder: "
                                "refused in a batch folder"));
  pf_run_free(&r);
}

/* fit takes what inspect takes (issue 14 §3; batch shares the option list): a record name
 * without .hea, --signal NUMBER, --from/--to in hh:mm:ss, on the master
 * header of a multi-segment record. */
static void test_fit_takes_record_names_numbers_and_times(void **state) {
  (void)state;
  char m[1024];
  snprintf(m, sizeof m, "%s/datasets/raw/physionet-mimicdb/041s", pf_test_shared_dir());
  char hea[1100];
  snprintf(hea, sizeof hea, "%s.hea", m);
  if (!pf_test_exists(hea)) skip();
  const char *out = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("fit", m, "--params", "fits/aorta.ini", "-o", out, "--signal", "3",
                               "--from", "0:02", "--to", "00:00:10", "--profile", "off", NULL);
  if (r.status != 0) print_error("%s", r.err);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char rep[1200];
  snprintf(rep, sizeof rep, "%s/041s.json", out);
  char *j = pf_test_read_file(rep);
  assert_non_null(j);
  /* 8 s of the 16 s (24 beats in all): 12 beats */
  assert_non_null(strstr(j, "\"beats_found\":\t12,"));
  free(j);
  r = pf_run_cli("fit", m, "--params", "fits/aorta.ini", "-o", out, "--from", "1:70", NULL);
  assert_int_equal(r.status, 2);
  assert_non_null(strstr(r.err, "--from needs a time >= 0 (seconds or hh:mm:ss), got '1:70'"));
  pf_run_free(&r);
}

/* The hash of a WFDB input covers its .dat files: a changed sample
 * changes it (batch --resume refits; issue 14 §3). */
static void test_a_changed_dat_changes_the_input_hash(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char hea[512], dat[512];
  snprintf(hea, sizeof hea, "%s/h.hea", dir);
  snprintf(dat, sizeof dat, "%s/h.dat", dir);
  FILE *f = fopen(hea, "w");
  assert_non_null(f);
  fputs("h 1 125 100\nh.dat 16 20/mmHg 16 0 0 0 0 ABP\n", f);
  fclose(f);
  f = fopen(dat, "wb");
  assert_non_null(f);
  for (int i = 0; i < 200; i++) fputc(i % 7, f);
  fclose(f);
  char a[65], b[65], c[65];
  struct pf_error err = {0};
  assert_int_equal(pf_recording_sha256(hea, a, &err), PF_OK);
  assert_int_equal(pf_recording_sha256(dir, b, &err) == PF_OK, 0); /* a folder is no record */
  snprintf(hea, sizeof hea, "%s/h", dir); /* the record name gives the same hash */
  assert_int_equal(pf_recording_sha256(hea, b, &err), PF_OK);
  assert_string_equal(a, b);
  f = fopen(dat, "r+b");
  assert_non_null(f);
  fseek(f, 100, SEEK_SET);
  fputc(99, f);
  fclose(f);
  assert_int_equal(pf_recording_sha256(hea, c, &err), PF_OK);
  assert_string_not_equal(a, c);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_binformats_format_equals_rdsamp),
      cmocka_unit_test(test_format_212_odd_tail_equals_rdsamp),
      cmocka_unit_test(test_multi_segment_fixed_layout_through_the_master_header),
      cmocka_unit_test(test_multi_segment_variable_layout_gaps_and_absent_files),
      cmocka_unit_test(test_bad_header_fields_are_named),
      cmocka_unit_test(test_long_lines_and_long_names),
      cmocka_unit_test(test_fifo_is_refused_without_opening),
      cmocka_unit_test(test_a_header_pointing_outside_is_refused_in_a_batch),
      cmocka_unit_test(test_fit_takes_record_names_numbers_and_times),
      cmocka_unit_test(test_a_changed_dat_changes_the_input_hash),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
