/* test_plot.c: the plot adapter (plot.h, plot_plplot.c): valid PNG and SVG
 * files, non-finite values skipped without touching the axes, atomic
 * writes (bad paths give PF_ERR_IO and leave nothing behind), invalid
 * figures refused, and plots from several threads at once. */
#include <dirent.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "helpers.h"
#include "report/plot.h"

#define N 160

/* Data for the figures: a pulse-like curve and its residuals. */
struct data {
  double t[N], p[N], q[N], r[N];
};

static void fill(struct data *d) {
  for (int i = 0; i < N; i++) {
    d->t[i] = i / 160.0;
    d->p[i] = 80 + 40 * exp(-pow((d->t[i] - 0.2) / 0.07, 2));
    d->q[i] = d->p[i] + 3 * sin(30 * d->t[i]);
    d->r[i] = 0.5 * sin(7.0 * i);
  }
}

/* Writes a two-panel figure (fit over residuals) to path. */
static enum pf_status two_panels(const char *path, enum pf_plot_format fmt,
                                 struct pf_error *err) {
  struct data d;
  fill(&d);
  struct pf_plot_series top[] = {
      {"measured", d.t, d.q, N, PF_PLOT_POINTS, -1},
      {"model P", d.t, d.p, N, PF_PLOT_LINE, 0},
      {"P_s + P_ref", d.t, d.q, N, PF_PLOT_DASHED, 0}};
  struct pf_plot_series bottom[] = {{"residual", d.t, d.r, N, PF_PLOT_POINTS, 0}};
  struct pf_plot_panel panels[] = {{NULL, "P (mmHg)", top, 3, 3, 0},
                                   {"t (s)", "residual (mmHg)", bottom, 1, 1, 0}};
  return pf_plot_write(path, fmt, "test # figure τ", panels, 2, err);
}

/* Size of a file in bytes, -1 when it does not exist. */
static long file_size(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

/* Number of entries in dir other than . and .. */
static int count_entries(const char *dir) {
  DIR *d = opendir(dir);
  int n = 0;
  struct dirent *e;
  while (d != NULL && (e = readdir(d)) != NULL)
    if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0) n++;
  if (d != NULL) closedir(d);
  return n;
}

static void test_png_has_signature_ihdr_and_is_not_trivial(void **state) {
  (void)state;
  char path[128];
  snprintf(path, sizeof path, "%s/fig.png", pf_test_temp_dir());
  struct pf_error err = {0};
  assert_int_equal(two_panels(path, PF_PLOT_PNG, &err), PF_OK);
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  unsigned char b[24];
  assert_int_equal(fread(b, 1, sizeof b, f), sizeof b);
  fclose(f);
  /* PNG signature and IHDR chunk: the PNG specification (ISO/IEC 15948), §5.2
   * and §11.2.2; the width is the documented 1000 px of plot.h. */
  assert_memory_equal(b, "\x89PNG\r\n\x1a\n", 8);
  assert_memory_equal(b + 12, "IHDR", 4);
  long width = ((long)b[16] << 24) | ((long)b[17] << 16) | ((long)b[18] << 8) | b[19];
  assert_int_equal(width, 1000);
  assert_true(file_size(path) > 10000); /* a blank page compresses to ~3 kB */
}

static void test_svg_is_xml_with_an_svg_element(void **state) {
  (void)state;
  char path[128];
  snprintf(path, sizeof path, "%s/fig.SVG", pf_test_temp_dir());
  struct pf_error err = {0};
  assert_int_equal(pf_plot_format_from_path(path), PF_PLOT_SVG);
  assert_int_equal(two_panels(path, PF_PLOT_SVG, &err), PF_OK);
  char *text = pf_test_read_file(path);
  assert_non_null(text);
  assert_true(strncmp(text, "<?xml", 5) == 0);
  char *svg = strstr(text, "<svg");
  assert_non_null(svg);
  assert_non_null(strstr(svg, "xmlns=\"http://www.w3.org/2000/svg\""));
  assert_non_null(strstr(svg, "</svg>"));
  assert_true(strlen(text) > 10000);
  free(text);
}

/* Draws one point series (x, y) of n points into path. */
static enum pf_status points(const char *path, enum pf_plot_format fmt, const double *x,
                             const double *y, size_t n) {
  struct pf_plot_series s[] = {{"data", x, y, n, PF_PLOT_POINTS, 0}};
  struct pf_plot_panel pa[] = {{"x (1)", "y (1)", s, 1, 1, 0}};
  return pf_plot_write(path, fmt, "points", pa, 1, NULL);
}

/* 1 when the files a and b have the same bytes. */
static int same_bytes(const char *a, const char *b) {
  FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
  int same = fa != NULL && fb != NULL, ca, cb;
  while (same && ((ca = getc(fa)) != EOF) | ((cb = getc(fb)) != EOF)) same = ca == cb;
  if (fa != NULL) fclose(fa);
  if (fb != NULL) fclose(fb);
  return same;
}

static void test_non_finite_points_are_skipped_and_do_not_move_the_axes(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char a[128], b[128];
  snprintf(a, sizeof a, "%s/a.png", dir);
  snprintf(b, sizeof b, "%s/b.png", dir);
  double x[] = {0, 1, 2, 3, NAN, 5, INFINITY};
  double y[] = {1, 4, 2, 3, 100, -INFINITY, 7};
  /* The last three points are not finite in x or y: the picture must be the
   * same, byte for byte, as that of the first four alone. */
  assert_int_equal(points(a, PF_PLOT_PNG, x, y, 4), PF_OK);
  assert_int_equal(points(b, PF_PLOT_PNG, x, y, 7), PF_OK);
  assert_true(file_size(a) > 1000);
  assert_true(same_bytes(a, b));
}

static void test_all_non_finite_or_empty_series_still_plot(void **state) {
  (void)state;
  char path[128];
  snprintf(path, sizeof path, "%s/empty.png", pf_test_temp_dir());
  double x[] = {NAN, NAN, 1}, y[] = {NAN, 2, INFINITY};
  struct pf_plot_series s[] = {{"nothing", x, y, 3, PF_PLOT_LINE, 0},
                               {"none", NULL, NULL, 0, PF_PLOT_DASHED, 0}};
  struct pf_plot_panel pa[] = {{"x (1)", "y (1)", s, 2, 1, 1}};
  struct pf_error err = {0};
  assert_int_equal(pf_plot_write(path, PF_PLOT_PNG, NULL, pa, 1, &err), PF_OK);
  assert_true(file_size(path) > 1000);
}

static void test_missing_directory_is_io_error_and_writes_nothing(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char path[160];
  snprintf(path, sizeof path, "%s/no/such/dir/fig.png", dir);
  struct pf_error err = {0};
  assert_int_equal(two_panels(path, PF_PLOT_PNG, &err), PF_ERR_IO);
  assert_non_null(strstr(err.file, "fig.png"));
  assert_true(err.msg[0] != '\0');
  assert_int_equal(count_entries(dir), 0);
}

/* Colours past the palette repeat it (issue 15: a fit of 7 terms has 8
 * flow series and asked for colour 11, which was refused after the fit). */
static void test_colours_past_the_palette_repeat_it(void **state) {
  (void)state;
  char path[160];
  snprintf(path, sizeof path, "%s/many.png", pf_test_temp_dir());
  double x[] = {0, 1}, y[PF_PLOT_MAX_SERIES][2];
  struct pf_plot_series s[PF_PLOT_MAX_SERIES];
  for (int k = 0; k < PF_PLOT_MAX_SERIES; k++) {
    y[k][0] = k;
    y[k][1] = k + 1;
    s[k] = (struct pf_plot_series){"s", x, y[k], 2, PF_PLOT_LINE, 1 + k};
  }
  struct pf_plot_panel pa[] = {{"x", "y", s, PF_PLOT_MAX_SERIES, 1, 0}};
  struct pf_error err = {0};
  assert_int_equal(pf_plot_write(path, PF_PLOT_PNG, NULL, pa, 1, &err), PF_OK);
  assert_true(file_size(path) > 1000);
}

static void test_unrenamable_target_is_io_error_and_leaves_no_temporary(void **state) {
  (void)state;
  /* The target is an existing directory: the temporary file is drawn, the
   * rename fails, and the temporary must be gone. */
  const char *dir = pf_test_temp_dir();
  char path[160];
  snprintf(path, sizeof path, "%s/fig.png", dir);
  assert_int_equal(mkdir(path, 0755), 0);
  struct pf_error err = {0};
  assert_int_equal(two_panels(path, PF_PLOT_PNG, &err), PF_ERR_IO);
  assert_int_equal(count_entries(dir), 1);
  rmdir(path);
}

static void test_existing_file_is_replaced_whole(void **state) {
  (void)state;
  const char *path = pf_test_write_temp("old contents\n", ".png");
  assert_non_null(path);
  assert_int_equal(two_panels(path, PF_PLOT_PNG, NULL), PF_OK);
  char *text = pf_test_read_file(path);
  assert_non_null(text);
  assert_memory_equal(text, "\x89PNG", 4);
  free(text);
}

static void test_invalid_figures_are_refused_before_writing(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char path[160];
  snprintf(path, sizeof path, "%s/bad.png", dir);
  double x[] = {0, 1};
  struct pf_plot_series s[] = {{"a", x, NULL, 2, PF_PLOT_LINE, 0}};
  struct pf_plot_series c[] = {{"a", x, x, 2, PF_PLOT_LINE, -2}}; /* below black (-1) */
  struct pf_plot_panel pa[] = {{"x", "y", s, 1, 1, 0}};
  struct pf_plot_panel pc[] = {{"x", "y", c, 1, 1, 0}};
  struct pf_error err = {0};
  assert_int_equal(pf_plot_write(path, PF_PLOT_PNG, NULL, pa, 0, &err), PF_ERR_INVALID);
  assert_int_equal(pf_plot_write(path, PF_PLOT_PNG, NULL, pa, 1, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "series 1"));
  assert_int_equal(pf_plot_write(path, PF_PLOT_PNG, NULL, pc, 1, &err), PF_ERR_INVALID);
  assert_int_equal(pf_plot_write(path, PF_PLOT_NONE, NULL, pc, 1, &err), PF_ERR_INVALID);
  assert_int_equal(count_entries(dir), 0);
}

static void test_format_from_path_by_extension(void **state) {
  (void)state;
  assert_int_equal(pf_plot_format_from_path("a/b.png"), PF_PLOT_PNG);
  assert_int_equal(pf_plot_format_from_path("B.PNG"), PF_PLOT_PNG);
  assert_int_equal(pf_plot_format_from_path("fig.svg"), PF_PLOT_SVG);
  assert_int_equal(pf_plot_format_from_path("fig.pdf"), PF_PLOT_NONE);
  assert_int_equal(pf_plot_format_from_path("dir.png/fig"), PF_PLOT_NONE);
  assert_int_equal(pf_plot_format_from_path("fig"), PF_PLOT_NONE);
}

/* One thread's work: two plots into its own directory. */
static void *plot_thread(void *arg) {
  const char *dir = arg;
  char path[160];
  int ok = 1;
  for (int i = 0; i < 2; i++) {
    snprintf(path, sizeof path, "%s/t%d.%s", dir, i, i ? "svg" : "png");
    ok &= two_panels(path, i ? PF_PLOT_SVG : PF_PLOT_PNG, NULL) == PF_OK;
    ok &= file_size(path) > 10000;
  }
  return ok ? arg : NULL;
}

static void test_plots_from_several_threads_all_succeed(void **state) {
  (void)state;
  enum { T = 4 };
  pthread_t th[T];
  char dirs[T][64];
  for (int i = 0; i < T; i++) {
    snprintf(dirs[i], sizeof dirs[i], "%s", pf_test_temp_dir());
    assert_int_equal(pthread_create(&th[i], NULL, plot_thread, dirs[i]), 0);
  }
  for (int i = 0; i < T; i++) {
    void *r = NULL;
    pthread_join(th[i], &r);
    assert_non_null(r);
    assert_int_equal(count_entries(dirs[i]), 2);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_png_has_signature_ihdr_and_is_not_trivial),
      cmocka_unit_test(test_svg_is_xml_with_an_svg_element),
      cmocka_unit_test(test_non_finite_points_are_skipped_and_do_not_move_the_axes),
      cmocka_unit_test(test_all_non_finite_or_empty_series_still_plot),
      cmocka_unit_test(test_missing_directory_is_io_error_and_writes_nothing),
      cmocka_unit_test(test_unrenamable_target_is_io_error_and_leaves_no_temporary),
      cmocka_unit_test(test_existing_file_is_replaced_whole),
      cmocka_unit_test(test_invalid_figures_are_refused_before_writing),
      cmocka_unit_test(test_colours_past_the_palette_repeat_it),
      cmocka_unit_test(test_format_from_path_by_extension),
      cmocka_unit_test(test_plots_from_several_threads_all_succeed),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
