/* plot_plplot.c: the plot adapter (plot.h) over PLplot and its cairo
 * drivers (memcairo for PNG, svgcairo). The only file that includes
 * PLplot. Each plot gets a fresh PLplot stream (plmkstrm ... plend1). A PNG
 * is rendered into memory under the PLplot lock and encoded outside it
 * (png_write.h), so batch threads compress their plots in parallel; an SVG
 * is drawn into its file. Both go through a temporary file renamed into
 * place (output.h). */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <plplot.h>

#include "io/png_write.h"
#include "io/output.h"
#include "report/plot.h"

/* PLplot keeps its streams and driver tables in process-wide globals and is
 * not thread-safe. This mutex serialises every PLplot call of the library;
 * it is the one justified piece of static state in pulsefit (it holds no
 * data, only exclusion). */
static pthread_mutex_t plplot_lock = PTHREAD_MUTEX_INITIALIZER;

/* cmap0 entries: background, axes, grid, then the series palette. */
enum { COL_BG = 0, COL_AXES = 1, COL_GRID = 2, COL_FIRST = 3 };

/* White background, black axes, light grey grid, then ten distinct series
 * colours (the "tableau 10" palette). */
static const PLINT PALETTE_R[] = {255, 0, 225, 31, 255, 44, 214, 148, 140, 227, 127, 188, 23};
static const PLINT PALETTE_G[] = {255, 0, 225, 119, 127, 160, 39, 103, 86, 119, 127, 189, 190};
static const PLINT PALETTE_B[] = {255, 0, 225, 180, 14, 44, 40, 189, 75, 194, 127, 34, 207};

#define PAGE_W 1000          /* page width, px (PNG) or pt (SVG) */
#define MARGIN_L 95.0        /* left margin (y numbers and label), px */
#define MARGIN_R 25.0        /* right margin without a legend, px */
#define MARGIN_T 50.0        /* top margin with a title, px */
#define TITLE_LINE 22.0      /* height of a second title line, px */
#define TITLE_CHAR_W 9.0     /* title text width per character, px (1.2 x the legend's) */
#define MARGIN_T0 20.0       /* top margin without a title, px */
#define MARGIN_B 65.0        /* bottom margin (x numbers and label), px */
#define PANEL_GAP 24.0       /* gap between panels sharing x, px */
#define PANEL_GAP_OWN 70.0   /* gap under a panel with its own x numbers, px */
#define LEGEND_CHAR_W 7.5    /* legend text width per character, px */
#define LEGEND_EXTRA 80.0    /* legend sample line, padding and gap, px */
#define TEXT_SCALE 0.62      /* character size relative to PLplot's default */
#define AXIS_DIGITS 7        /* longest axis number before PLplot uses an exponent */
#define POINT_SCALE 0.8      /* size of a point marker, same reference */

/* Axis range [lo, hi] of finite values; lo > hi while empty. */
struct range {
  double lo, hi; /* limits, data units */
};

/* Widens rx and ry to the points (x[i], y[i]) whose both coordinates are
 * finite; a point with a non-finite coordinate is skipped entirely. */
static void range_add(struct range *rx, struct range *ry, const double *x,
                      const double *y, size_t n) {
  for (size_t i = 0; i < n; i++)
    if (isfinite(x[i]) && isfinite(y[i])) {
      rx->lo = fmin(rx->lo, x[i]);
      rx->hi = fmax(rx->hi, x[i]);
      ry->lo = fmin(ry->lo, y[i]);
      ry->hi = fmax(ry->hi, y[i]);
    }
}

/* Makes r drawable: [0, 1] when empty, widened when flat, padded by pad
 * (fraction of its width) on both sides. */
static void range_finish(struct range *r, double pad) {
  if (!(r->lo <= r->hi)) {
    r->lo = 0;
    r->hi = 1;
  }
  if (r->hi - r->lo <= 1e-12 * fmax(1.0, fabs(r->lo))) {
    double w = fabs(r->lo) > 0 ? 0.05 * fabs(r->lo) : 0.5;
    r->lo -= w;
    r->hi += w;
  }
  double w = r->hi - r->lo;
  r->lo -= pad * w;
  r->hi += pad * w;
}

/* Copies text into buf, doubling PLplot's escape character '#', so labels
 * are plain text. Truncates to fit. Returns buf. */
static const char *plain(const char *text, char *buf, size_t size) {
  size_t j = 0;
  for (const char *s = text ? text : ""; *s != '\0' && j + 2 < size; s++) {
    if (*s == '#') buf[j++] = '#';
    buf[j++] = *s;
  }
  buf[j] = '\0';
  return buf;
}

/* 1 when PLplot has the device called name (a cairo driver). */
static int have_device(const char *name) {
  const char *menu[128], *dev[128];
  const char **pm = menu, **pd = dev;
  int n = 128;
  plgDevs(&pm, &pd, &n);
  for (int i = 0; i < n; i++)
    if (strcmp(dev[i], name) == 0) return 1;
  return 0;
}

/* Checks the figure before anything is opened. */
static enum pf_status check_figure(const struct pf_plot_panel *panels, int n_panels,
                                   enum pf_plot_format fmt, struct pf_error *err) {
  if (fmt != PF_PLOT_PNG && fmt != PF_PLOT_SVG)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "unknown plot format (use .png or .svg)");
  if (panels == NULL || n_panels < 1 || n_panels > PF_PLOT_MAX_PANELS)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "a plot needs 1 to %d panels, got %d",
                        PF_PLOT_MAX_PANELS, n_panels);
  for (int p = 0; p < n_panels; p++) {
    const struct pf_plot_panel *pa = &panels[p];
    if (pa->n_series < 0 || pa->n_series > PF_PLOT_MAX_SERIES ||
        (pa->n_series > 0 && pa->series == NULL))
      return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                          "panel %d: needs 0 to %d series, got %d", p + 1,
                          PF_PLOT_MAX_SERIES, pa->n_series);
    for (int s = 0; s < pa->n_series; s++) {
      const struct pf_plot_series *se = &pa->series[s];
      if (se->n > 0 && (se->x == NULL || se->y == NULL))
        return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                            "panel %d, series %d: no data arrays", p + 1, s + 1);
      if (se->color < -1)
        return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                            "panel %d, series %d: colour %d is not -1 or more", p + 1,
                            s + 1, se->color);
    }
  }
  return PF_OK;
}

/* The layout of a figure in normalised page coordinates. */
struct layout {
  double x0, x1;                          /* viewport left and right edges */
  double y0[PF_PLOT_MAX_PANELS];          /* bottom edge of each panel */
  double y1[PF_PLOT_MAX_PANELS];          /* top edge of each panel */
  int numbered_x[PF_PLOT_MAX_PANELS];     /* 1 when the panel numbers its x axis */
  struct range x[PF_PLOT_MAX_PANELS];     /* x range of each panel */
  struct range y[PF_PLOT_MAX_PANELS];     /* y range of each panel */
  int height;                             /* page height, px or pt */
  int n_title;                            /* title lines: 0, 1 or 2 */
  char title[2][256];                     /* the title, split to fit */
};

/* Splits title into lay->title: one line when it fits the width the
 * plot's centre leaves on either side (the title is centred over the
 * panels, which the legend pushes left), else two, broken at the "; " or
 * ", " (else the space) that best balances them. A long title (file
 * name, status, u_c with its set and verdict) ran off the page's left
 * edge. */
static void split_title(const char *title, struct layout *lay) {
  lay->n_title = 0;
  if (title == NULL) return;
  double centre_px = 0.5 * (lay->x0 + lay->x1) * PAGE_W;
  double half_px = fmin(centre_px, PAGE_W - centre_px) - 10.0;
  size_t fit = half_px > 0 ? (size_t)(2.0 * half_px / TITLE_CHAR_W) : 0;
  size_t n = strlen(title);
  snprintf(lay->title[0], sizeof lay->title[0], "%s", title);
  lay->n_title = 1;
  if (n <= fit) return;
  size_t best = 0, best_len = n;
  for (int pass = 0; pass < 2 && best == 0; pass++)
    for (size_t i = 1; i + 1 < n; i++) {
      int brk = pass == 0 ? (title[i] == ' ' && (title[i - 1] == ';' || title[i - 1] == ','))
                          : title[i] == ' ';
      size_t longer = i > n - i - 1 ? i : n - i - 1;
      if (brk && longer < best_len) best = i, best_len = longer;
    }
  if (best == 0) return;
  snprintf(lay->title[0], sizeof lay->title[0], "%.*s", (int)best, title);
  snprintf(lay->title[1], sizeof lay->title[1], "%s", title + best + 1);
  lay->n_title = 2;
}

/* Longest legend label of the figure, in bytes; 0 when there is none. */
static size_t longest_label(const struct pf_plot_panel *panels, int n_panels) {
  size_t m = 0;
  for (int p = 0; p < n_panels; p++)
    for (int s = 0; s < panels[p].n_series; s++)
      if (panels[p].series[s].label != NULL && strlen(panels[p].series[s].label) > m)
        m = strlen(panels[p].series[s].label);
  return m;
}

/* Axis ranges of every panel, shared x among the panels with own_x = 0. */
static void compute_ranges(const struct pf_plot_panel *panels, int n_panels,
                           struct layout *lay) {
  struct range shared = {INFINITY, -INFINITY};
  for (int p = 0; p < n_panels; p++) {
    lay->x[p] = (struct range){INFINITY, -INFINITY};
    lay->y[p] = (struct range){INFINITY, -INFINITY};
    for (int s = 0; s < panels[p].n_series; s++) {
      const struct pf_plot_series *se = &panels[p].series[s];
      range_add(&lay->x[p], &lay->y[p], se->x, se->y, se->n);
    }
    if (!panels[p].own_x) {
      if (lay->x[p].lo < shared.lo) shared.lo = lay->x[p].lo;
      if (lay->x[p].hi > shared.hi) shared.hi = lay->x[p].hi;
    }
  }
  for (int p = 0; p < n_panels; p++) {
    if (!panels[p].own_x) lay->x[p] = shared;
    range_finish(&lay->x[p], 0.0);
    range_finish(&lay->y[p], 0.05);
  }
}

/* Places the panels: heights by weight, gaps, legend room on the right. */
static void compute_layout(const struct pf_plot_panel *panels, int n_panels,
                           const char *title, struct layout *lay) {
  size_t lab = longest_label(panels, n_panels);
  lay->x0 = MARGIN_L / PAGE_W;
  lay->x1 = 1.0 - (MARGIN_R + (lab > 0 ? LEGEND_EXTRA + LEGEND_CHAR_W * (double)(lab < 40 ? lab : 40)
                                       : 0.0)) / PAGE_W;
  int last_shared = -1;
  for (int p = 0; p < n_panels; p++)
    if (!panels[p].own_x) last_shared = p;
  double wsum = 0, gaps = 0;
  for (int p = 0; p < n_panels; p++) {
    lay->numbered_x[p] = panels[p].own_x || p == last_shared;
    wsum += panels[p].weight > 0 ? panels[p].weight : 1.0;
    if (p > 0) gaps += lay->numbered_x[p - 1] ? PANEL_GAP_OWN : PANEL_GAP;
  }
  lay->height = 560 + 160 * (n_panels - 1);
  double h = lay->height;
  split_title(title, lay);
  double top = 1.0 - (lay->n_title > 0 ? MARGIN_T + TITLE_LINE * (lay->n_title - 1) : MARGIN_T0) / h;
  double avail = top - (MARGIN_B + gaps) / h;
  for (int p = 0; p < n_panels; p++) {
    if (p > 0) top -= (lay->numbered_x[p - 1] ? PANEL_GAP_OWN : PANEL_GAP) / h;
    double w = panels[p].weight > 0 ? panels[p].weight : 1.0;
    lay->y1[p] = top;
    lay->y0[p] = top - avail * w / wsum;
    top = lay->y0[p];
  }
}

/* cmap0 index of series s. */
static PLINT series_color(const struct pf_plot_series *se, int s) {
  if (se->color == -1) return COL_AXES;
  if (se->color > 0) return COL_FIRST + (se->color - 1) % PF_PLOT_N_COLORS;
  return COL_FIRST + s % PF_PLOT_N_COLORS;
}

/* Draws one series, broken at non-finite points. */
static void draw_series(const struct pf_plot_series *se, int s) {
  plcol0(series_color(se, s));
  pllsty(se->style == PF_PLOT_DASHED ? 3 : 1);
  plwidth(se->style == PF_PLOT_POINTS ? 1.0 : 2.0);
  size_t i = 0;
  while (i < se->n) {
    while (i < se->n && !(isfinite(se->x[i]) && isfinite(se->y[i]))) i++;
    size_t j = i;
    while (j < se->n && isfinite(se->x[j]) && isfinite(se->y[j])) j++;
    if (j > i) {
      if (se->style == PF_PLOT_POINTS) {
        plschr(0, POINT_SCALE);
        plstring((PLINT)(j - i), se->x + i, se->y + i, "•");
        plschr(0, TEXT_SCALE);
      }
      else if (j - i >= 2)
        plline((PLINT)(j - i), se->x + i, se->y + i);
    }
    i = j;
  }
  pllsty(1);
  plwidth(1.0);
}

/* The legend of a panel, outside its right edge, top-aligned. */
static void draw_legend(const struct pf_plot_panel *pa) {
  PLINT opt[PF_PLOT_MAX_SERIES], col[PF_PLOT_MAX_SERIES], sty[PF_PLOT_MAX_SERIES];
  PLINT snum[PF_PLOT_MAX_SERIES], tcol[PF_PLOT_MAX_SERIES];
  PLFLT wid[PF_PLOT_MAX_SERIES], sscale[PF_PLOT_MAX_SERIES];
  const char *text[PF_PLOT_MAX_SERIES], *sym[PF_PLOT_MAX_SERIES];
  char buf[PF_PLOT_MAX_SERIES][96];
  int n = 0;
  for (int s = 0; s < pa->n_series; s++) {
    const struct pf_plot_series *se = &pa->series[s];
    if (se->label == NULL) continue;
    int pts = se->style == PF_PLOT_POINTS;
    opt[n] = pts ? PL_LEGEND_SYMBOL : PL_LEGEND_LINE;
    col[n] = series_color(se, s);
    tcol[n] = COL_AXES;
    sty[n] = se->style == PF_PLOT_DASHED ? 3 : 1;
    wid[n] = 2.0;
    snum[n] = 1;
    sscale[n] = POINT_SCALE;
    sym[n] = "•";
    text[n] = plain(se->label, buf[n], sizeof buf[n]);
    n++;
  }
  if (n == 0) return;
  PLFLT w, h;
  pllegend(&w, &h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
           PL_POSITION_OUTSIDE | PL_POSITION_RIGHT, 0.015, 0.0, 0.06,
           COL_BG, COL_GRID, 1, 0, 0, n, opt, 0.8, TEXT_SCALE, 1.9, 0.0, tcol, text, NULL,
           NULL, NULL, NULL, col, sty, wid, col, sscale, snum, sym);
}

#define Y_TICK_PX 35.0 /* least height of a numbered y tick, px or pt */

/* 1 when every finite y of the panel is a whole number (counts). */
static int whole_numbers(const struct pf_plot_panel *pa) {
  int any = 0;
  for (int s = 0; s < pa->n_series; s++)
    for (size_t i = 0; i < pa->series[s].n; i++) {
      double y = pa->series[s].y[i];
      if (!isfinite(y)) continue;
      if (y != floor(y)) return 0;
      any = 1;
    }
  return any;
}

/* A tick interval of 1, 2 or 5 x 10^k giving at most n ticks over range. */
static double tick_step(double range, int n) {
  if (!(range > 0) || n < 1) return 0;
  double raw = range / n, mag = pow(10.0, floor(log10(raw))), f = raw / mag;
  return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * mag;
}

/* Draws panel p of the figure. */
static void draw_panel(const struct pf_plot_panel *pa, int p, const struct layout *lay) {
  char buf[256];
  plvpor(lay->x0, lay->x1, lay->y0[p], lay->y1[p]);
  plwind(lay->x[p].lo, lay->x[p].hi, lay->y[p].lo, lay->y[p].hi);
  plsxax(AXIS_DIGITS, 0); /* numbers like 0.0005 in full, no "(x10^-4)" */
  plsyax(AXIS_DIGITS, 0);
  /* At most one numbered y tick per Y_TICK_PX of panel height: a thin
   * strip (a residual panel) gets two or three, not a crowded column. */
  int max_ticks = (int)((lay->y1[p] - lay->y0[p]) * lay->height / Y_TICK_PX);
  double ytick = tick_step(lay->y[p].hi - lay->y[p].lo, max_ticks < 3 ? 3 : max_ticks);
  if (whole_numbers(pa) && ytick < 1) ytick = 1; /* counts: no tick between two of them */
  plcol0(COL_GRID);
  plbox("g", 0, 0, "g", ytick, 0);
  plcol0(COL_AXES);
  plbox(lay->numbered_x[p] ? "bcnst" : "bcst", 0, 0, "bcnstv", ytick, 0);
  if (pa->xlabel != NULL && lay->numbered_x[p])
    plmtex("b", 2.8, 0.5, 0.5, plain(pa->xlabel, buf, sizeof buf));
  if (pa->ylabel != NULL) plmtex("l", 5.2, 0.5, 0.5, plain(pa->ylabel, buf, sizeof buf));
  if (p == 0) {
    plschr(0, 1.2 * TEXT_SCALE);
    for (int l = 0; l < lay->n_title; l++)
      plmtex("t", 1.3 + 1.7 * (lay->n_title - 1 - l), 0.5, 0.5, plain(lay->title[l], buf, sizeof buf));
    plschr(0, TEXT_SCALE);
  }
  for (int s = 0; s < pa->n_series; s++) draw_series(&pa->series[s], s);
  plcol0(COL_AXES);
  draw_legend(pa);
}

/* Opens a fresh PLplot stream: PNG into the RGB image rgb (PAGE_W x
 * height), SVG into the file tmp. Returns its number, or -1. */
static PLINT open_stream(const char *tmp, unsigned char *rgb, enum pf_plot_format fmt,
                         int height, PLINT *errcode, char *errmsg) {
  PLINT strm = -1;
  plmkstrm(&strm);
  if (strm < 0) return -1;
  plsError(errcode, errmsg);
  if (fmt == PF_PLOT_PNG) {
    plsdev("memcairo");
    plsmem(PAGE_W, height, rgb);
  } else {
    plsdev("svgcairo");
    plsfnam(tmp);
    plspage(0, 0, PAGE_W, height, 0, 0);
  }
  plscmap0(PALETTE_R, PALETTE_G, PALETTE_B, (PLINT)(sizeof PALETTE_R / sizeof *PALETTE_R));
  plspause(0);
  plinit();
  pladv(0);
  plschr(0, TEXT_SCALE);
  return strm;
}

/* Draws the whole figure (into rgb for PNG, tmp for SVG) under the PLplot
 * lock. */
static enum pf_status draw_locked(const char *tmp, unsigned char *rgb, enum pf_plot_format fmt,
                                  const struct pf_plot_panel *panels,
                                  int n_panels, const struct layout *lay,
                                  struct pf_error *err) {
  const char *dev = fmt == PF_PLOT_PNG ? "memcairo" : "svgcairo";
  if (!have_device(dev))
    return pf_error_set(err, PF_ERR_INTERNAL, NULL, 0,
                        "PLplot has no '%s' device (install plplot-driver-cairo)", dev);
  PLINT code = 0;
  char msg[1024] = "";
  if (open_stream(tmp, rgb, fmt, lay->height, &code, msg) < 0)
    return pf_error_set(err, PF_ERR_INTERNAL, NULL, 0, "PLplot: cannot create a stream");
  for (int p = 0; p < n_panels && code == 0; p++) draw_panel(&panels[p], p, lay);
  plend1();
  if (code != 0) {
    char *nl;
    while ((nl = strchr(msg, '\n')) != NULL) *nl = ' ';
    return pf_error_set(err, PF_ERR_INTERNAL, NULL, 0, "PLplot:%s", msg);
  }
  return PF_OK;
}

enum pf_status pf_plot_write(const char *path, enum pf_plot_format fmt,
                             const char *title, const struct pf_plot_panel *panels,
                             int n_panels, struct pf_error *err) {
  struct pf_out o;
  enum pf_status st = pf_plot_write_staged(&o, path, fmt, title, panels, n_panels, err);
  return st == PF_OK ? pf_out_publish(&o, err) : st;
}

enum pf_status pf_plot_write_staged(struct pf_out *out, const char *path,
                                    enum pf_plot_format fmt, const char *title,
                                    const struct pf_plot_panel *panels, int n_panels,
                                    struct pf_error *err) {
  memset(out, 0, sizeof *out);
  enum pf_status st = check_figure(panels, n_panels, fmt, err);
  if (st != PF_OK) return st;
  if (strcmp(path, "-") == 0 && fmt == PF_PLOT_SVG)
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "an SVG plot needs a file, not '-'");
  struct layout lay;
  compute_ranges(panels, n_panels, &lay);
  compute_layout(panels, n_panels, title, &lay);
  struct pf_out o;
  if ((st = pf_out_open(&o, path, err)) != PF_OK) return st;
  size_t bytes = (size_t)PAGE_W * (size_t)lay.height * 3;
  unsigned char *rgb = fmt == PF_PLOT_PNG ? malloc(bytes) : NULL;
  if (fmt == PF_PLOT_PNG && rgb == NULL) st = pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  if (rgb != NULL) memset(rgb, 255, bytes); /* memcairo draws over what is there: white */
  if (st == PF_OK) {
    pthread_mutex_lock(&plplot_lock);
    st = draw_locked(o.tmp, rgb, fmt, panels, n_panels, &lay, err);
    pthread_mutex_unlock(&plplot_lock);
  }
  if (st == PF_OK && rgb != NULL) st = pf_png_write_rgb(o.f, path, PAGE_W, lay.height, rgb, err);
  free(rgb);
  if (st == PF_OK) fflush(o.f);
  if (st == PF_OK) fseek(o.f, 0, SEEK_END);
  if (st == PF_OK && ftell(o.f) <= 0)
    st = pf_error_set(err, PF_ERR_IO, path, 0, "PLplot wrote an empty plot");
  if (st != PF_OK) {
    pf_out_abort(&o);
    if (err != NULL && err->file[0] == '\0') snprintf(err->file, sizeof err->file, "%s", path);
    return st;
  }
  /* An SVG was written by PLplot through its own handle; o.f still refers
   * to the same file, so finishing syncs it. */
  st = pf_out_finish(&o, err);
  *out = o;
  return st;
}

enum pf_plot_format pf_plot_format_from_path(const char *path) {
  const char *dot = path != NULL ? strrchr(path, '.') : NULL;
  if (dot == NULL || strchr(dot, '/') != NULL) return PF_PLOT_NONE;
  if (strcasecmp(dot, ".png") == 0) return PF_PLOT_PNG;
  if (strcasecmp(dot, ".svg") == 0) return PF_PLOT_SVG;
  return PF_PLOT_NONE;
}
