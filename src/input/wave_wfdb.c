/* wave_wfdb.c: a small reader of PhysioNet WFDB records (.hea + .dat):
 * the record and signal lines of the header, formats 16, 80 and 212, frames
 * with several samples of a signal (e.g. 212x4), skew and byte offsets, and
 * the scaling physical = (digital - baseline) / gain. One signal is
 * extracted (--signal NAME, default the arterial pressure). Multi-segment
 * records are not read. Written from the WFDB header(5) and signal(5)
 * specifications; libbiosig is not used. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "pulsefit/units.h"
#include "input/readers.h"
#include "input/series.h"

#define WFDB_MAX_SIGNALS 64

/* One signal line of a header. */
struct wfdb_signal {
  char file[256];    /* data file name, relative to the header */
  int format;        /* 16, 80 or 212 */
  int spf;           /* samples per frame */
  int skew;          /* skew in samples */
  long offset;       /* byte offset of the first sample */
  double gain;       /* digital units per physical unit */
  double baseline;   /* digital value of physical zero */
  char units[32];    /* physical units, "mV" when not given */
  char name[64];     /* description (signal name) */
};

/* A parsed header. */
struct wfdb_header {
  char dir[4096];    /* directory of the header, with a trailing '/' or "" */
  double fs_hz;      /* frame frequency */
  long nsamp;        /* frames, -1 when not given */
  int nsig;          /* signals */
  struct wfdb_signal sig[WFDB_MAX_SIGNALS]; /* signal lines */
};

/* The header path of a record given as X, X.hea or X.dat. */
static void header_path(const char *path, char *out, size_t size) {
  size_t n = strlen(path);
  if (n > 4 && (pf_streq_ci(path + n - 4, ".hea") || pf_streq_ci(path + n - 4, ".dat")))
    n -= 4;
  snprintf(out, size, "%.*s.hea", (int)n, path);
}

/* Parses "212x4:2+512" into format, spf, skew, offset. */
static int parse_format(const char *tok, struct wfdb_signal *s) {
  char *end = NULL;
  errno = 0;
  s->format = (int)strtol(tok, &end, 10);
  if (end == tok || errno) return -1;
  s->spf = 1;
  s->skew = 0;
  s->offset = 0;
  while (*end) {
    char c = *end++;
    char *e2 = NULL;
    long v = strtol(end, &e2, 10);
    if (e2 == end || v < 0) return -1;
    if (c == 'x') s->spf = (int)v;
    else if (c == ':') s->skew = (int)v;
    else if (c == '+') s->offset = v;
    else return -1;
    end = e2;
  }
  return s->spf >= 1 ? 0 : -1;
}

/* Parses "12.84(-1605)/mmHg" into gain, baseline (NAN when absent), units. */
static int parse_gain(const char *tok, struct wfdb_signal *s) {
  char *end = NULL;
  errno = 0;
  s->gain = strtod(tok, &end);
  if (end == tok || errno || !isfinite(s->gain)) return -1;
  s->baseline = NAN;
  if (*end == '(') {
    char *e2 = NULL;
    s->baseline = (double)strtol(end + 1, &e2, 10);
    if (e2 == end + 1 || *e2 != ')') return -1;
    end = e2 + 1;
  }
  if (*end == '/') snprintf(s->units, sizeof s->units, "%s", end + 1);
  else if (*end != '\0') return -1;
  if (s->gain == 0) s->gain = 200; /* WFDB default */
  return 0;
}

/* Parses one signal line (fields after the file name are optional). */
static int parse_signal(char *line, struct wfdb_signal *s) {
  memset(s, 0, sizeof *s);
  snprintf(s->units, sizeof s->units, "mV");
  char *save = NULL, *tok[8];
  int n = 0;
  for (; n < 8; n++) {
    tok[n] = strtok_r(n ? NULL : line, " \t", &save);
    if (tok[n] == NULL) break;
  }
  if (n < 2) return -1;
  snprintf(s->file, sizeof s->file, "%s", tok[0]);
  if (parse_format(tok[1], s) != 0) return -1;
  s->gain = 200;
  s->baseline = NAN;
  if (n > 2 && parse_gain(tok[2], s) != 0) return -1;
  double adczero = 0;
  if (n > 4) {
    char *e = NULL;
    adczero = strtod(tok[4], &e);
    if (*e != '\0') return -1;
  }
  if (isnan(s->baseline)) s->baseline = adczero;
  char *desc = save ? save : NULL;
  if (n == 8 && desc) {
    while (*desc == ' ' || *desc == '\t') desc++;
    size_t len = strcspn(desc, "\r\n");
    while (len > 0 && (desc[len - 1] == ' ' || desc[len - 1] == '\t')) len--;
    snprintf(s->name, sizeof s->name, "%.*s", (int)len, desc);
  }
  return 0;
}

/* Parses the record line: name[/nseg] nsig [fs[/cf][(base)]] [nsamp] ... */
static enum pf_status parse_record(const char *hp, char *line, long ln,
                                   struct wfdb_header *h, struct pf_error *err) {
  char *save = NULL;
  char *name = strtok_r(line, " \t", &save);
  char *nsig = strtok_r(NULL, " \t", &save);
  char *fs = strtok_r(NULL, " \t", &save);
  char *ns = strtok_r(NULL, " \t", &save);
  if (name == NULL || nsig == NULL)
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "record line needs a name and a signal count");
  if (strchr(name, '/') != NULL)
    return pf_error_set(err, PF_ERR_INVALID, hp, ln,
                        "multi-segment record: read one segment's .hea instead");
  char *e = NULL;
  h->nsig = (int)strtol(nsig, &e, 10);
  if (*e != '\0' || h->nsig < 1 || h->nsig > WFDB_MAX_SIGNALS)
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "bad signal count '%s'", nsig);
  h->fs_hz = fs ? strtod(fs, &e) : 250;
  if (!(h->fs_hz > 0) || (fs && e == fs))
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "bad sampling frequency '%s'", fs);
  h->nsamp = -1;
  if (ns != NULL) {
    h->nsamp = strtol(ns, &e, 10);
    if (*e != '\0' || h->nsamp < 0)
      return pf_error_set(err, PF_ERR_PARSE, hp, ln, "bad sample count '%s'", ns);
  }
  return PF_OK;
}

/* Reads and parses the header of the record at path. */
static enum pf_status read_header(const char *path, char *hp, size_t hsize,
                                  struct wfdb_header *h, struct pf_error *err) {
  header_path(path, hp, hsize);
  FILE *f = fopen(hp, "r");
  if (f == NULL)
    return pf_error_set(err, PF_ERR_IO, hp, 0, "cannot open: %s", strerror(errno));
  const char *slash = strrchr(hp, '/');
  snprintf(h->dir, sizeof h->dir, "%.*s", slash ? (int)(slash - hp + 1) : 0, hp);
  char line[1024];
  long ln = 0;
  int got = -1;
  enum pf_status st = PF_OK;
  while (st == PF_OK && fgets(line, sizeof line, f) != NULL) {
    ln++;
    line[strcspn(line, "\r\n")] = '\0';
    if (pf_blank(line) || line[0] == '#') continue;
    if (got < 0) st = parse_record(hp, line, ln, h, err);
    else if (got < h->nsig && parse_signal(line, &h->sig[got]) != 0)
      st = pf_error_set(err, PF_ERR_PARSE, hp, ln, "malformed signal line");
    got++;
    if (got >= h->nsig && got > 0) break;
  }
  fclose(f);
  if (st == PF_OK && got < h->nsig)
    st = pf_error_set(err, PF_ERR_PARSE, hp, ln, "header lists %d signal lines, "
                      "found %d", h->nsig, got < 0 ? 0 : got);
  return st;
}

/* Index of the signal to read: by name, else the first arterial pressure. */
static int pick_signal(const struct wfdb_header *h, const char *want) {
  for (int k = 0; want && k < h->nsig; k++)
    if (pf_streq_ci(h->sig[k].name, want)) return k;
  if (want) return -1;
  static const char *const pref[] = {"ABP", "ART", "AOBP", "BP", "RADIAL", "AO"};
  for (size_t p = 0; p < sizeof pref / sizeof pref[0]; p++)
    for (int k = 0; k < h->nsig; k++)
      if (pf_streq_ci(h->sig[k].name, pref[p])) return k;
  return -1;
}

/* Bytes of one frame of the file of signal k, and k's sample offset in it. */
static int frame_layout(const struct wfdb_header *h, int k, int *per_frame,
                        int *first) {
  *per_frame = 0;
  *first = -1;
  for (int i = 0; i < h->nsig; i++) {
    if (strcmp(h->sig[i].file, h->sig[k].file) != 0) continue;
    if (h->sig[i].format != h->sig[k].format) return -1;
    if (i == k) *first = *per_frame;
    *per_frame += h->sig[i].spf;
  }
  return 0;
}

/* Decodes sample j (0-based in the file's sample stream) of format fmt. */
static int decode(const unsigned char *b, size_t nb, int fmt, size_t j, int *v) {
  if (fmt == 16) {
    if (2 * j + 1 >= nb) return -1;
    int x = b[2 * j] | (b[2 * j + 1] << 8);
    *v = x >= 32768 ? x - 65536 : x;
    return *v == -32768 ? 1 : 0;
  }
  if (fmt == 80) {
    if (j >= nb) return -1;
    *v = (int)b[j] - 128;
    return *v == -128 ? 1 : 0;
  }
  size_t g = 3 * (j / 2); /* format 212: two 12-bit samples in 3 bytes */
  if (g + 2 >= nb) return -1;
  int x = j % 2 == 0 ? b[g] | ((b[g + 1] & 0x0F) << 8) : b[g + 2] | ((b[g + 1] & 0xF0) << 4);
  *v = x >= 2048 ? x - 4096 : x;
  return *v == -2048 ? 1 : 0;
}

/* Largest data file part read into memory (a day of a 7-signal 212
 * record at 125 Hz is 260 MB). */
#define WFDB_MAX_DATA_BYTES (512L << 20)

/* Reads at most max bytes of the data file into memory (max < 0: the whole
 * file). Refuses what is not a regular file (/dev/zero, a FIFO) and a part
 * larger than WFDB_MAX_DATA_BYTES. */
static enum pf_status slurp(const char *path, long max, unsigned char **buf,
                            size_t *n, struct pf_error *err) {
  FILE *f = fopen(path, "rb");
  if (f == NULL)
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  struct stat sb;
  if (fstat(fileno(f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
    fclose(f);
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "not a regular file");
  }
  if (max < 0 || max > (long)sb.st_size) max = (long)sb.st_size;
  if (max > WFDB_MAX_DATA_BYTES) {
    fclose(f);
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "the record needs %ld bytes of "
                        "this file, more than the %ld MiB limit (read a shorter "
                        "record or segment)", max, WFDB_MAX_DATA_BYTES >> 20);
  }
  unsigned char *b = malloc((size_t)max + 1);
  if (b == NULL) {
    fclose(f);
    return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  }
  *n = fread(b, 1, (size_t)max, f);
  fclose(f);
  *buf = b;
  return PF_OK;
}

/* Bytes of the data file that signal k's samples can lie in: the offset
 * plus nsamp frames, or -1 (the whole file) when nsamp is not given. */
static long bytes_needed(const struct wfdb_header *h, int k) {
  const struct wfdb_signal *g = &h->sig[k];
  double bytes = g->format == 16 ? 2 : g->format == 80 ? 1 : 1.5;
  long per_frame = 0;
  for (int i = 0; i < h->nsig; i++)
    if (strcmp(h->sig[i].file, g->file) == 0) per_frame += h->sig[i].spf;
  if (h->nsamp < 0) return -1;
  double need = (double)g->offset + bytes * (double)per_frame * ((double)h->nsamp + 1) + 3;
  return need > (double)WFDB_MAX_DATA_BYTES ? WFDB_MAX_DATA_BYTES + 1 : (long)need;
}

/* Pressure scale (to mmHg) of a units string, 0 when not a pressure. */
static double pressure_scale(const char *units) {
  static const char *const names[] = {"mmHg", "kPa", "Pa", "cmH2O"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (pf_streq_ci(units, names[i]))
      return pf_unit_find(names[i])->to_si / PF_PA_PER_MMHG;
  return 0;
}

/* Decodes every sample of signal k into s. */
static enum pf_status extract(const char *dp, const struct wfdb_header *h, int k,
                              const unsigned char *b, size_t nb,
                              struct pf_series *s, struct pf_error *err) {
  const struct wfdb_signal *g = &h->sig[k];
  int per_frame, first;
  if (frame_layout(h, k, &per_frame, &first) != 0)
    return pf_error_set(err, PF_ERR_INVALID, dp, 0, "mixed formats in one file");
  if ((size_t)g->offset > nb)
    return pf_error_set(err, PF_ERR_PARSE, dp, 0, "byte offset %ld of signal '%s' is "
                        "past the end of the data (%zu bytes)", g->offset, g->name, nb);
  b += g->offset;
  nb -= (size_t)g->offset;
  double bits = g->format == 16 ? 2 : g->format == 80 ? 1 : 1.5;
  long frames = (long)((double)nb / (bits * per_frame));
  if (h->nsamp >= 0 && h->nsamp > frames)
    return pf_error_set(err, PF_ERR_PARSE, dp, 0, "data ends at frame %ld; the header "
                        "says %ld frames", frames + 1, h->nsamp);
  if (h->nsamp >= 0) frames = h->nsamp;
  double scale = pressure_scale(g->units);
  for (long fr = g->skew; fr < frames; fr++)
    for (int m = 0; m < g->spf; m++) {
      int v;
      size_t j = (size_t)fr * (size_t)per_frame + (size_t)first + (size_t)m;
      long sample = (fr - g->skew) * g->spf + m + 1;
      int r = decode(b, nb, g->format, j, &v);
      if (r < 0) return pf_error_set(err, PF_ERR_PARSE, dp, 0, "sample %ld: data file too short", sample);
      if (r > 0)
        return pf_error_set(err, PF_ERR_INVALID, dp, 0, "sample %ld (t = %.3f s) of "
                            "%s is marked invalid (no signal)", sample,
                            (double)(sample - 1) / (h->fs_hz * g->spf), g->name);
      if (pf_series_push(s, 0, (v - g->baseline) / g->gain * scale, sample) != PF_OK)
        return pf_error_set(err, PF_ERR_NOMEM, dp, 0, "out of memory");
    }
  return PF_OK;
}

/* Lists the signal names of h into buf for messages. */
static void list_names(const struct wfdb_header *h, char *buf, size_t size) {
  buf[0] = '\0';
  for (int k = 0; k < h->nsig; k++) {
    size_t len = strlen(buf);
    snprintf(buf + len, size - len, "%s%s", k ? ", " : "", h->sig[k].name);
  }
}

enum pf_status pf_read_wfdb_series(const char *path, const struct pf_read_opts *o,
                                   struct pf_series *s, struct pf_input_report *rep,
                                   struct pf_error *err) {
  (void)rep;
  struct wfdb_header *h = calloc(1, sizeof *h);
  char hp[4096], dp[4096 + 256], names[512];
  if (h == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  enum pf_status st = read_header(path, hp, sizeof hp, h, err);
  int k = st == PF_OK ? pick_signal(h, o->signal) : -1;
  if (st == PF_OK && k < 0) {
    list_names(h, names, sizeof names);
    st = pf_error_set(err, PF_ERR_INVALID, hp, 0, "no signal %s%s%s (signals: %s; "
                      "choose one with --signal)", o->signal ? "'" : "an arterial "
                      "pressure", o->signal ? o->signal : "", o->signal ? "'" : "", names);
  }
  if (st == PF_OK && pressure_scale(h->sig[k].units) == 0)
    st = pf_error_set(err, PF_ERR_INVALID, hp, 0, "signal '%s' is in '%s', not a "
                      "pressure unit", h->sig[k].name, h->sig[k].units);
  if (st == PF_OK && h->sig[k].format != 16 && h->sig[k].format != 80 &&
      h->sig[k].format != 212)
    st = pf_error_set(err, PF_ERR_INVALID, hp, 0, "signal '%s': WFDB format %d is "
                      "not supported (16, 80, 212 are)", h->sig[k].name, h->sig[k].format);
  unsigned char *buf = NULL;
  size_t nb = 0;
  if (st == PF_OK) {
    snprintf(dp, sizeof dp, "%s%s", h->dir, h->sig[k].file);
    st = slurp(dp, bytes_needed(h, k), &buf, &nb, err);
  }
  if (st == PF_OK) {
    s->by_sample = 1;
    s->rate_hz = h->fs_hz * h->sig[k].spf;
    snprintf(s->signal, sizeof s->signal, "%s", h->sig[k].name);
    st = extract(dp, h, k, buf, nb, s, err);
  }
  free(buf);
  free(h);
  return st;
}
