/* test_bad_inputs.c: the bad-input catalogue (tests/bad-inputs/, the table
 * in docs/reliability.md). Each file goes through the CLI command it
 * belongs to (inspect, model or fit) with its output in a fresh temporary
 * directory, and the test checks the exit code, that stderr is the one
 * line "pulsefit: error: FILE...: what" with the expected words, that the
 * output directory is still empty, and that the input's bytes did not
 * change. Files that are odd but valid (CRLF, a UTF-8 byte-order mark) must
 * be read (exit 0). The huge cases (a 1-million-character line, a million
 * columns, a 2 GB sparse file) are generated here, never committed. */
#include <dirent.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "helpers.h"

#define BAD "tests/bad-inputs/"

/* The command a case runs. */
enum cmd { INSPECT, MODEL, FIT, MANIFEST };

/* One catalogue entry. */
struct bad_case {
  const char *file;     /* under tests/bad-inputs/ (or an absolute path) */
  enum cmd cmd;         /* command */
  int exit_code;        /* expected exit status */
  const char *message;  /* words the error line must contain ("" for exit 0) */
};

static const struct bad_case cases[] = {
    {"empty.csv", INSPECT, 3, "no samples in the file"},
    {"header-only.csv", INSPECT, 3, "no samples in the file"},
    {"binary-garbage.csv", INSPECT, 3, "binary data (a NUL byte at byte 27): not a text file"},
    {"utf16le-bom.csv", INSPECT, 3, "UTF-16 text (byte-order mark FF FE): save the file as UTF-8"},
    {"utf8-bom.csv", INSPECT, 0, ""},
    {"crlf.csv", INSPECT, 0, ""},
    {"nan.csv", INSPECT, 3, ":121: pressure_mmHg cell 'nan' is not a finite number"},
    {"inf.csv", INSPECT, 3, ":121: pressure_mmHg cell 'inf' is not a finite number"},
    {"1e999.csv", INSPECT, 3, ":121: pressure_mmHg cell '1e999' is not a finite number"},
    {"decimal-comma.csv", INSPECT, 3, ":2: the row has 4 fields, the first row 2 (a comma used as the decimal mark?"},
    {"time-not-increasing.csv", INSPECT, 3, ":202: time is not increasing: t = 1.99 s after 2 s"},
    {"one-column.csv", INSPECT, 3, "no time column: give the sampling rate with --rate HZ"},
    /* the attack on issue 15's fixes (test_attack.c): hex was read as a number (0x43 = 67
     * mmHg), 1e301 mmHg gave a 300-digit SBP with exit 0, a step of 8e9 s "out of memory" */
    {"csv-hex-pressure.csv", INSPECT, 3, ":2: pressure_mmHg cell '0x43' is not a finite number"},
    {"csv-unit-furlongs.csv", INSPECT, 3, ":1: pressure column 'pressure_furlongs': unknown pressure unit 'furlongs'"},
    {"csv-unit-furlongs.csv", FIT, 3, ":1: pressure column 'pressure_furlongs': unknown pressure unit 'furlongs'"},
    {"csv-unit-psi.csv", INSPECT, 3, ":1: pressure column 'P (psi)': unknown pressure unit 'psi'"},
    {"csv-unit-fortnights.csv", INSPECT, 3, ":1: time column 'time_fortnights': unknown time unit 'fortnights'"},
    {"csv-pressure-1e301.csv", INSPECT, 3, ":2: pressure 4.35e+301 mmHg is beyond +-1e+06 mmHg"},
    {"csv-time-step-8e9s.csv", INSPECT, 3, "sampling step 8e+09 s (1.25e-10 Hz) is too slow"},
    {"csv-time-step-8e9s.csv", FIT, 3, "too slow to resolve a pulse"},
    {"pwa-rate-zero_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE '0' is not a sampling rate: it must be a positive number of Hz"},
    {"pwa-rate-negative_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE '-128' is not a sampling rate"},
    /* issue 15 #6 (../shared/repro/sphygmocor-bad-rate-silently-128): never 128 Hz in silence */
    {"pwa-rate_250Hz_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE '250Hz' is not a sampling rate"},
    {"pwa-rate_nan_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE 'nan' is not a sampling rate"},
    {"pwa-rate_inf_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE 'inf' is not a sampling rate"},
    {"pwa-rate_abc_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE 'abc' is not a sampling rate"},
    {"pwa-rate_hex_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE '0x40' is not a sampling rate"},
    /* an empty SAMPLE_RATE was "FILE:1: SAMPLE_RATE 'SP' is not a sampling rate" (the next name) */
    {"pwa-rate-empty_pwa.txt", INSPECT, 3, ":2: SAMPLE_RATE is empty: it must be a positive number of Hz"},
    {"pwa-rate_250Hz_pwa.txt", FIT, 3, ":2: SAMPLE_RATE '250Hz' is not a sampling rate"},
    {"wfdb-rate-zero.hea", INSPECT, 3, ":1: bad sampling frequency '0'"},
    {"wfdb-rate-negative.hea", INSPECT, 3, ":1: bad sampling frequency '-100'"},
    {"wfdb-truncated.hea", INSPECT, 3, "data ends at frame 201; the header says 400 frames"},
    {"wfdb-missing-dat.hea", INSPECT, 3, "no-such-file.dat: cannot open: No such file"},
    {"empty.csv", FIT, 3, "no samples in the file"},
    {"binary-garbage.csv", FIT, 3, "not a text file"},
    {"wfdb-truncated.hea", FIT, 3, "data ends at frame 201"},
    {"params-empty.ini", MODEL, 3, "no [solitary] section"},
    {"params-binary-garbage.ini", MODEL, 3, ":1: binary data (a NUL byte at byte 29): not a parameter file"},
    {"params-utf16le-bom.ini", MODEL, 3, ":1: UTF-16 text (byte-order mark FF FE)"},
    {"params-utf8-bom.ini", MODEL, 0, ""},
    {"params-crlf.ini", MODEL, 0, ""},
    {"params-unknown-section.ini", MODEL, 3, ":35: unknown section [wall]"},
    {"params-unknown-key.ini", MODEL, 3, ":25: unknown key 'zeta' in [term F]"},
    {"params-missing-key.ini", MODEL, 3, ":20: missing required key 'sigma0' in [term F]"},
    {"params-duplicate-key.ini", MODEL, 3, ":31: duplicate key 'h' in [term F]"},
    {"params-no-equals.ini", MODEL, 3, ":24: expected 'key = value', '[section]' or a comment"},
    {"params-no-solitary.ini", MODEL, 3, "no [solitary] section"},
    {"params-bad-number.ini", MODEL, 3, ":31: [term F] '5..0' is not a finite number (key z)"},
    {"params-decimal-comma.ini", MODEL, 3, ":31: [term F] '5,0' is not a finite number (key z)"},
    {"params-nan.ini", MODEL, 3, ":22: [term F] 'nan' is not a finite number (key c)"},
    {"params-1e999.ini", MODEL, 3, ":22: [term F] '1e999' is not a finite number (key c)"},
    {"params-unknown-unit.ini", MODEL, 3, ":31: [term F] unknown unit 'furlong'"},
    {"params-wrong-dimension.ini", MODEL, 3, ":21: [term F] unit 'mm' is a length, but q is"},
    {"params-R0-zero.ini", MODEL, 3, ":33: F.R0 = 0 m is outside its domain (> 0)"},
    {"params-h-negative.ini", MODEL, 3, ":30: F.h = -0.0005 m is outside its domain (> 0)"},
    {"params-t_b-zero.ini", MODEL, 3, ":28: F.t_b = 0 s is outside its domain (> 0)"},
    {"params-n-zero.ini", MODEL, 3, ":24: F.n = 0  is outside its domain (an integer >= 1)"},
    {"params-n-not-integer.ini", MODEL, 3, ":24: F.n = 2.5  is outside its domain"},
    {"params-fit-bounds-reversed.ini", MODEL, 3, ":23: [term F] fit bounds of kappa need LO < HI"},
    {"params-fit-outside-bounds.ini", MODEL, 3, ":23: [term F] kappa = 5 lies outside its fit bounds"},
    {"params-fit-incomplete.ini", MODEL, 3, ":23: [term F] expected 'NUMBER [UNIT] [fit LO HI]'"},
    {"params-eps-b2-nonpositive.ini", MODEL, 3, ":20: term F: eps_b^2 = -0.981005 <= 0, but Eq. (24) needs eps_b > 0"},
    {"params-n-zero.ini", FIT, 3, ":24: F.n = 0  is outside its domain"},
    {"manifest-dotdot.csv", MANIFEST, 3, "manifest-dotdot.csv:2: path '../../datasets/mimic_041s01_abp_beat1.csv' is outside the manifest's directory"},
    {"manifest-absolute-outside.csv", MANIFEST, 3, "manifest-absolute-outside.csv:2: path '/etc/passwd' is outside the manifest's directory"},
};

/* Bytes of a file (malloc'd), *n its size; NULL when unreadable. */
static char *slurp(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  if (f == NULL) return NULL;
  fseek(f, 0, SEEK_END);
  long len = ftell(f);
  rewind(f);
  char *b = malloc((size_t)len + 1);
  if (b != NULL) *n = fread(b, 1, (size_t)len, f);
  fclose(f);
  return b;
}

/* Number of entries of dir other than . and .. (-1 when it does not exist). */
static int entries(const char *dir) {
  DIR *d = opendir(dir);
  if (d == NULL) return -1;
  int n = 0;
  struct dirent *e;
  while ((e = readdir(d)) != NULL) n += strcmp(e->d_name, ".") && strcmp(e->d_name, "..");
  closedir(d);
  return n;
}

/* Runs the command of case c on path with its output in dir. */
static struct pf_run run_case(enum cmd cmd, const char *path, const char *dir) {
  char out[256];
  if (cmd == INSPECT) {
    snprintf(out, sizeof out, "%s/beat.csv", dir);
    return pf_run_cli("inspect", path, "--beat-out", out, NULL);
  }
  if (cmd == MODEL) {
    snprintf(out, sizeof out, "%s/out.csv", dir);
    return pf_run_cli("model", path, "-o", out, NULL);
  }
  snprintf(out, sizeof out, "%s/fit", dir);
  if (cmd == MANIFEST)
    return pf_run_cli("batch", "--manifest", path, "--params", "fits/aorta.ini", "-o", out, "-q",
                      NULL);
  if (strstr(path, ".ini") != NULL)
    return pf_run_cli("fit", "datasets/sphygmocor_named_pwa.txt", "--params", path, "-o",
                      out, "-q", NULL);
  return pf_run_cli("fit", path, "--params", "fits/aorta.ini", "-o", out, "-q", NULL);
}

/* Runs one case and checks everything the catalogue promises. */
static void check_case(const struct bad_case *c) {
  char path[512];
  snprintf(path, sizeof path, "%s%s", c->file[0] == '/' ? "" : BAD, c->file);
  size_t n0 = 0, n1 = 0;
  char *before = slurp(path, &n0);
  assert_non_null(before);
  const char *dir = pf_test_temp_dir();
  struct pf_run r = run_case(c->cmd, path, dir);
  if (r.status != c->exit_code || (c->exit_code && strstr(r.err, c->message) == NULL))
    print_error("%s: exit %d, stderr: %s", path, r.status, r.err);
  assert_int_equal(r.status, c->exit_code);
  if (c->exit_code != 0) {
    /* one line: "pulsefit: error: FILE...: what" */
    assert_true(strncmp(r.err, "pulsefit: error: ", 17) == 0);
    assert_non_null(strstr(r.err, c->message));
    assert_non_null(strchr(r.err, '\n'));
    assert_true(strchr(r.err, '\n')[1] == '\0');
    assert_int_equal(entries(dir), 0);
  } else {
    assert_true(entries(dir) >= 1);
  }
  char *after = slurp(path, &n1);
  assert_non_null(after);
  assert_true(n0 == n1 && memcmp(before, after, n0) == 0);
  free(before);
  free(after);
  pf_run_free(&r);
}

static void test_each_catalogue_file_fails_cleanly_or_reads(void **state) {
  (void)state;
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) check_case(&cases[i]);
}

/* Writes a generated case to a temporary file; returns its path. */
static const char *generated(const char *text) { return pf_test_write_temp(text, ".csv"); }

/* Issue 15: a flat line longer than a beat (3.2 s) has no beats: exit 3,
 * saying it is flat (docs/cli.md: a flat beat of up to 3 s is fitted and
 * reported unfittable, exit 4). */
static void test_a_long_flat_line_is_exit_3_and_a_short_one_exit_4(void **state) {
  (void)state;
  char text[16384] = "time_s,pressure_mmHg\n";
  size_t k = strlen(text);
  for (int i = 0; i < 410; i++) k += (size_t)snprintf(text + k, sizeof text - k, "%.6f,80\n", i / 128.0);
  struct bad_case c = {generated(text), INSPECT, 3, "a flat line: 3.2 s of recording within 0.00 mmHg, no beats"};
  check_case(&c);
  struct bad_case f = {c.file, FIT, 3, "a flat line: 3.2 s"};
  check_case(&f);
  k = strlen("time_s,pressure_mmHg\n");
  text[k] = '\0';
  for (int i = 0; i < 128; i++) k += (size_t)snprintf(text + k, sizeof text - k, "%.6f,80\n", i / 128.0);
  const char *one = generated(text);
  struct pf_run r = pf_run_cli("fit", one, "--params", "fits/aorta.ini", "-o", pf_test_temp_dir(),
                               "--profile", "off", NULL);
  assert_int_equal(r.status, 4);
  pf_run_free(&r);
}

/* Issue 15: a CSV given as a pipe (`<(cat f.csv)`) is read once. */
static void test_a_piped_csv_is_read_once(void **state) {
  (void)state;
  char cmd[1024];
  snprintf(cmd, sizeof cmd, "cat datasets/pwdb_subj0244_aortic_root.csv | %s inspect /dev/stdin",
           getenv("PULSEFIT") ? getenv("PULSEFIT") : "build/pulsefit");
  FILE *p = popen(cmd, "r");
  assert_non_null(p);
  char out[8192];
  size_t n = fread(out, 1, sizeof out - 1, p);
  out[n] = '\0';
  assert_int_equal(pclose(p), 0);
  assert_non_null(strstr(out, "format         csv"));
  assert_non_null(strstr(out, "SBP"));
}

static void test_a_million_character_line_is_one_clear_error(void **state) {
  (void)state;
  size_t n = 1000000;
  char *text = malloc(n + 64);
  assert_non_null(text);
  int k = snprintf(text, 64, "time_s,pressure_mmHg\n0,80\n0.01,");
  memset(text + k, '8', n);
  strcpy(text + k + n, "\n");
  struct bad_case c = {generated(text), INSPECT, 3,
                       ":3: pressure_mmHg cell '8888888888888888888888888888888888888888' "
                       "is not a finite number"};
  check_case(&c);
  free(text);
}

static void test_a_million_columns_is_one_clear_error(void **state) {
  (void)state;
  size_t cols = 1000000;
  char *text = malloc(2 * cols + 1);
  assert_non_null(text);
  for (size_t i = 0; i < cols; i++) {
    text[2 * i] = '1';
    text[2 * i + 1] = i + 1 < cols ? ',' : '\n';
  }
  text[2 * cols] = '\0';
  struct bad_case c = {generated(text), INSPECT, 3,
                       "only 1 sample(s): fewer samples than one beat"};
  check_case(&c);
  free(text);
}

/* A 2 GB sparse file (zeros, no disk blocks) is refused at once, with the
 * CLI's peak memory bounded (getrusage of the children: the largest of
 * every CLI run so far, all of them small). */
static void test_a_2_gb_file_is_refused_with_bounded_memory(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char path[256];
  snprintf(path, sizeof path, "%s/huge.csv", dir);
  int fd = open(path, O_CREAT | O_WRONLY | O_TRUNC, 0600);
  assert_true(fd >= 0);
  assert_int_equal(ftruncate(fd, 2L << 30), 0);
  close(fd);
  const char *out = pf_test_temp_dir();
  struct pf_run r = run_case(INSPECT, path, out);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "huge.csv:1: binary data (a NUL byte at byte 1): not a text file"));
  assert_int_equal(entries(out), 0);
  struct rusage ru;
  assert_int_equal(getrusage(RUSAGE_CHILDREN, &ru), 0);
  /* ru_maxrss in KiB; valgrind runs the CLI under memcheck (~150 MB) */
  assert_true(ru.ru_maxrss < 512 * 1024);
  pf_run_free(&r);
  unlink(path);
}

/* A .dat that is not a regular file (a link to /dev/zero) is refused, not
 * read for ever. */
static void test_a_wfdb_data_file_that_is_a_device_is_refused(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char hea[256], dat[256];
  snprintf(hea, sizeof hea, "%s/z.hea", dir);
  snprintf(dat, sizeof dat, "%s/z.dat", dir);
  FILE *f = fopen(hea, "w");
  assert_non_null(f);
  fputs("z 1 100 400\nz.dat 16 10(0)/mmHg 16 0 0 0 0 ABP\n", f);
  fclose(f);
  assert_int_equal(symlink("/dev/zero", dat), 0);
  struct bad_case c = {hea, INSPECT, 3, "z.dat: not a regular file"};
  check_case(&c);
  unlink(dat);
  unlink(hea);
}

/* An output that names the input is a usage error (exit 2) and the input
 * keeps its bytes: outputs never overwrite an input file. */
static void test_an_output_naming_the_input_is_refused(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char csv[256], ini[256], cmd[700];
  snprintf(csv, sizeof csv, "%s/in.csv", dir);
  snprintf(ini, sizeof ini, "%s/in.ini", dir);
  snprintf(cmd, sizeof cmd, "cp " BAD "crlf.csv %s && cp fits/aorta.ini %s", csv, ini);
  assert_int_equal(system(cmd), 0);
  size_t n0, n1, m0, m1;
  char *c0 = slurp(csv, &n0), *i0 = slurp(ini, &m0);
  struct pf_run r = pf_run_cli("inspect", csv, "--beat-out", csv, NULL);
  assert_int_equal(r.status, 2);
  assert_non_null(strstr(r.err, "would overwrite the input"));
  pf_run_free(&r);
  r = pf_run_cli("model", ini, "-o", ini, NULL);
  assert_int_equal(r.status, 2);
  assert_non_null(strstr(r.err, "would overwrite the parameter file"));
  pf_run_free(&r);
  char *c1 = slurp(csv, &n1), *i1 = slurp(ini, &m1);
  assert_true(n0 == n1 && memcmp(c0, c1, n0) == 0);
  assert_true(m0 == m1 && memcmp(i0, i1, m0) == 0);
  assert_int_equal(entries(dir), 2);
  free(c0);
  free(c1);
  free(i0);
  free(i1);
}

/* Runs `batch DIR -o OUTDIR` (or --manifest M when dir is NULL) and checks
 * the exit code and the one-line message. */
static void check_batch_outdir(const char *dir, const char *manifest, const char *outdir,
                               int exit_code, const char *message) {
  struct pf_run r = manifest ? pf_run_cli("batch", "--manifest", manifest, "--params",
                                          "fits/aorta.ini", "-o", outdir, "-q", NULL)
                             : pf_run_cli("batch", dir, "--params", "fits/aorta.ini", "-o",
                                          outdir, "-q", NULL);
  if (r.status != exit_code || strstr(r.err, message) == NULL)
    print_error("-o %s: exit %d, stderr: %s", outdir, r.status, r.err);
  assert_int_equal(r.status, exit_code);
  assert_true(strncmp(r.err, "pulsefit: error: ", 17) == 0);
  assert_non_null(strstr(r.err, message));
  assert_true(strchr(r.err, '\n')[1] == '\0');
  pf_run_free(&r);
}

/* Output directories of `pulsefit batch` that cannot be used: a regular
 * file (or a path below one), a directory nothing can be written in (we
 * run as root, which ignores permission bits, so /proc/self/fdinfo stands
 * for a read-only one), the input directory itself (DIR or the manifest's
 * directory). Each is one line and its exit code before any fit, nothing
 * is written and the input is unchanged. A missing OUTDIR is created (with
 * its parents) and only it is written. */
static void test_unusable_batch_output_directories_are_refused(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *other = pf_test_temp_dir();
  char csv[128], file[128], below[128], man[128], fresh[128], cmd[1024];
  snprintf(csv, sizeof csv, "%s/in.csv", dir);
  snprintf(man, sizeof man, "%s/m.csv", dir);
  snprintf(file, sizeof file, "%s/a-file", other);
  snprintf(below, sizeof below, "%s/a-file/out", other);
  snprintf(cmd, sizeof cmd, "cp " BAD "crlf.csv %s && printf 'id,aorta\\nx,in.csv\\n' > %s && "
           "printf 'keep' > %s", csv, man, file);
  assert_int_equal(system(cmd), 0);
  size_t n0, n1, m0, m1;
  char *c0 = slurp(csv, &n0), *f0 = slurp(file, &m0);
  check_batch_outdir(dir, NULL, file, 1, "a-file: output path exists and is not a directory");
  check_batch_outdir(dir, NULL, below, 1, "a-file: output path exists and is not a directory");
  check_batch_outdir(dir, NULL, "/proc/self/fdinfo", 1,
                     "/proc/self/fdinfo: cannot write in the output directory");
  check_batch_outdir(dir, NULL, dir, 2, "the output directory is the input directory");
  check_batch_outdir(NULL, man, dir, 2, "the output directory is the input directory");
  assert_int_equal(entries(dir), 2);
  assert_int_equal(entries(other), 1);
  char *c1 = slurp(csv, &n1), *f1 = slurp(file, &m1);
  assert_true(n0 == n1 && memcmp(c0, c1, n0) == 0);
  assert_true(m0 == m1 && memcmp(f0, f1, m0) == 0);
  /* missing (with a missing parent): created; an empty DIR gives just the summary */
  const char *empty = pf_test_temp_dir();
  snprintf(fresh, sizeof fresh, "%s/new/out", other);
  struct pf_run r = pf_run_cli("batch", empty, "--params", "fits/aorta.ini", "-o", fresh, "-q", NULL);
  assert_int_equal(r.status, 0);
  assert_int_equal(entries(fresh), 2); /* summary.csv, summary.json (no probe file left) */
  assert_int_equal(entries(other), 2);
  assert_int_equal(entries(empty), 0);
  pf_run_free(&r);
  free(c0), free(c1), free(f0), free(f1);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_each_catalogue_file_fails_cleanly_or_reads),
      cmocka_unit_test(test_a_million_character_line_is_one_clear_error),
      cmocka_unit_test(test_a_long_flat_line_is_exit_3_and_a_short_one_exit_4),
      cmocka_unit_test(test_a_piped_csv_is_read_once),
      cmocka_unit_test(test_a_million_columns_is_one_clear_error),
      cmocka_unit_test(test_a_2_gb_file_is_refused_with_bounded_memory),
      cmocka_unit_test(test_a_wfdb_data_file_that_is_a_device_is_refused),
      cmocka_unit_test(test_an_output_naming_the_input_is_refused),
      cmocka_unit_test(test_unusable_batch_output_directories_are_refused),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
