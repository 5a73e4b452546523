/* wave_wfdb.c: a reader of PhysioNet WFDB records (.hea + .dat): the
 * record and signal lines of the header (lines of any length), every
 * binary format of signal(5) (8, 16, 61, 80, 160, 212, 310, 311, 24, 32),
 * frames with several samples of a signal (e.g. 212x4), skew and byte
 * offsets, the scaling physical = (digital - baseline) / gain, and
 * multi-segment records (fixed and variable layout, `~` gaps) read through
 * the master header over the window --from/--to, opening only the segments
 * the window touches. One signal is extracted (--signal NAME or 0-based
 * NUMBER, default the arterial pressure). Written from the WFDB header(5)
 * and signal(5) specifications; libbiosig is not used. The FLAC formats
 * (508, 516, 524) are refused. */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "io/hash.h"
#include "pulsefit/units.h"
#include "input/readers.h"
#include "input/series.h"

#define WFDB_MAX_SIGNALS 64
#define WFDB_NAME_MAX 255       /* longest file name (NAME_MAX) */
#define WFDB_MAX_SPF 1000000L   /* samples of one signal in one frame */
#define WFDB_MAX_SEGMENTS 100000
#define WFDB_MAX_PHYS_MMHG 1e6  /* |pressure| beyond this is a broken scale */

/* One signal line of a header. */
struct wfdb_signal {
  char file[WFDB_NAME_MAX + 1]; /* data file name, relative to the header */
  int format;        /* 8, 16, 61, 80, 160, 212, 310, 311, 24, 32 */
  long spf;          /* samples per frame */
  long skew;         /* skew in samples */
  long offset;       /* byte offset of the first sample */
  double gain;       /* digital units per physical unit */
  double baseline;   /* digital value of physical zero */
  long initval;      /* format 8: the value before the first difference */
  char units[32];    /* physical units, "mV" when not given */
  char name[64];     /* description (signal name) */
  long line;         /* its header line */
};

/* One segment of a multi-segment record. */
struct wfdb_segment {
  char name[WFDB_NAME_MAX + 1]; /* record name, "~" for a gap */
  long nsamp;                   /* frames */
  long start;                   /* first frame in the record */
};

/* A parsed header. */
struct wfdb_header {
  char dir[4096];    /* directory of the header, with a trailing '/' or "" */
  double fs_hz;      /* frame frequency */
  long nsamp;        /* frames, -1 when not given */
  int nsig;          /* signals */
  struct wfdb_signal sig[WFDB_MAX_SIGNALS]; /* signal lines */
  long nseg;         /* 0: single segment; else segments in seg[] */
  struct wfdb_segment *seg;
};

/* The header path of a record given as X, X.hea or X.dat. */
static void header_path(const char *path, char *out, size_t size) {
  size_t n = strlen(path);
  if (n > 4 && (pf_streq_ci(path + n - 4, ".hea") || pf_streq_ci(path + n - 4, ".dat")))
    n -= 4;
  snprintf(out, size, "%.*s.hea", (int)n, path);
}

/* A whole token as a long (no trailing text, no overflow). */
static int parse_long(const char *tok, long *v) {
  char *e = NULL;
  errno = 0;
  long x = strtol(tok, &e, 10);
  if (e == tok || *e != '\0' || errno == ERANGE) return -1;
  *v = x;
  return 0;
}

/* Parses "212x4:2+512" into format, spf, skew, offset. */
static const char *parse_format(const char *tok, struct wfdb_signal *s) {
  char *end = NULL;
  errno = 0;
  long f = strtol(tok, &end, 10);
  if (end == tok || errno || f < 0 || f > 100000) return "format";
  s->format = (int)f;
  s->spf = 1;
  s->skew = 0;
  s->offset = 0;
  while (*end) {
    char c = *end++;
    char *e2 = NULL;
    errno = 0;
    long v = strtol(end, &e2, 10);
    if (e2 == end || v < 0 || errno == ERANGE) return "format";
    if (c == 'x') s->spf = v;
    else if (c == ':') s->skew = v;
    else if (c == '+') s->offset = v;
    else return "format";
    end = e2;
  }
  if (s->spf < 1 || s->spf > WFDB_MAX_SPF) return "samples per frame";
  if (s->skew > LONG_MAX / 8 || s->offset > LONG_MAX / 8) return "format";
  return NULL;
}

/* Parses "12.84(-1605)/mmHg" into gain, baseline (NAN when absent), units.
 * Returns the name of the bad field or NULL. */
static const char *parse_gain(const char *tok, struct wfdb_signal *s) {
  char *end = NULL;
  errno = 0;
  s->gain = strtod(tok, &end);
  if (end == tok || errno == ERANGE || !isfinite(s->gain)) return "gain";
  s->baseline = NAN;
  if (*end == '(') {
    char *e2 = NULL;
    errno = 0;
    long b = strtol(end + 1, &e2, 10);
    if (e2 == end + 1 || *e2 != ')' || errno == ERANGE) return "baseline";
    s->baseline = (double)b;
    end = e2 + 1;
  }
  if (*end == '/') snprintf(s->units, sizeof s->units, "%s", end + 1);
  else if (*end != '\0') return "gain";
  if (s->gain == 0) s->gain = 200; /* WFDB default */
  return NULL;
}

/* Parses one signal line (fields after the file name are optional).
 * Returns NULL or the name of the malformed field. */
static const char *parse_signal(char *line, struct wfdb_signal *s) {
  memset(s, 0, sizeof *s);
  snprintf(s->units, sizeof s->units, "mV");
  char *save = NULL, *tok[8];
  int n = 0;
  for (; n < 8; n++) {
    tok[n] = strtok_r(n ? NULL : line, " \t", &save);
    if (tok[n] == NULL) break;
  }
  if (n < 2) return "format (a signal line needs a file name and a format)";
  if (strlen(tok[0]) > WFDB_NAME_MAX) return "file name (longer than 255 characters)";
  snprintf(s->file, sizeof s->file, "%s", tok[0]);
  const char *bad = parse_format(tok[1], s);
  if (bad) return bad;
  s->gain = 200;
  s->baseline = NAN;
  if (n > 2 && (bad = parse_gain(tok[2], s)) != NULL) return bad;
  long adczero = 0;
  if (n > 4 && parse_long(tok[4], &adczero) != 0) return "ADC zero";
  if (n > 5 && parse_long(tok[5], &s->initval) != 0) return "initial value";
  if (isnan(s->baseline)) s->baseline = (double)adczero;
  char *desc = save ? save : NULL;
  if (n == 8 && desc) {
    while (*desc == ' ' || *desc == '\t') desc++;
    size_t len = strcspn(desc, "\r\n");
    while (len > 0 && (desc[len - 1] == ' ' || desc[len - 1] == '\t')) len--;
    snprintf(s->name, sizeof s->name, "%.*s", (int)len, desc);
  }
  return NULL;
}

/* Parses the sampling frequency field "fs[/cf[(cb)]]". */
static int parse_fs(const char *tok, double *fs) {
  char *e = NULL;
  errno = 0;
  *fs = strtod(tok, &e);
  if (e == tok || errno == ERANGE || !isfinite(*fs) || !(*fs > 0)) return -1;
  if (*e == '\0') return 0;
  if (*e != '/') return -1;
  double cf = strtod(e + 1, &e);
  if (!isfinite(cf)) return -1;
  if (*e == '(') {
    strtod(e + 1, &e);
    if (*e++ != ')') return -1;
  }
  return *e == '\0' ? 0 : -1;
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
  char *slash = strchr(name, '/');
  h->nseg = 0;
  if (slash != NULL && (parse_long(slash + 1, &h->nseg) != 0 || h->nseg < 1 ||
                        h->nseg > WFDB_MAX_SEGMENTS))
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "bad segment count '%s'", slash + 1);
  long ns_sig;
  if (parse_long(nsig, &ns_sig) != 0 || ns_sig < (h->nseg ? 0 : 1) ||
      ns_sig > WFDB_MAX_SIGNALS)
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "bad signal count '%s'", nsig);
  h->nsig = (int)ns_sig;
  h->fs_hz = 250;
  if (fs && parse_fs(fs, &h->fs_hz) != 0)
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "bad sampling frequency '%s'", fs);
  h->nsamp = -1;
  if (ns != NULL && (parse_long(ns, &h->nsamp) != 0 || h->nsamp < 0))
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "bad sample count '%s'", ns);
  return PF_OK;
}

/* Refuses path when it exists and is not a regular file, before any open
 * (a FIFO would block the open for ever). */
static enum pf_status regular_file(const char *path, struct pf_error *err) {
  struct stat sb;
  if (stat(path, &sb) == 0 && !S_ISREG(sb.st_mode))
    return pf_error_set(err, PF_ERR_INVALID, path, 0,
                        "not a regular file (a FIFO, device or folder)");
  return PF_OK;
}

/* Parses a segment line "name nsamp" of a master header. */
static enum pf_status parse_segment(const char *hp, char *line, long ln,
                                    struct wfdb_segment *g, struct pf_error *err) {
  char *save = NULL;
  char *name = strtok_r(line, " \t", &save);
  char *ns = strtok_r(NULL, " \t", &save);
  if (name == NULL || ns == NULL || parse_long(ns, &g->nsamp) != 0 || g->nsamp < 0)
    return pf_error_set(err, PF_ERR_PARSE, hp, ln, "malformed segment line");
  if (strlen(name) > WFDB_NAME_MAX)
    return pf_error_set(err, PF_ERR_INVALID, hp, ln, "segment name longer than 255 "
                        "characters");
  if (strchr(name, '/') != NULL)
    return pf_error_set(err, PF_ERR_INVALID, hp, ln, "segment '%s' names another folder",
                        name);
  snprintf(g->name, sizeof g->name, "%s", name);
  return PF_OK;
}

/* Reads and parses the header at hp (a .hea path). */
static enum pf_status read_header_file(const char *hp, struct wfdb_header *h,
                                       struct pf_error *err) {
  memset(h, 0, sizeof *h);
  enum pf_status st = regular_file(hp, err);
  if (st != PF_OK) return st;
  FILE *f = fopen(hp, "r");
  if (f == NULL)
    return pf_error_set(err, PF_ERR_IO, hp, 0, "cannot open: %s", strerror(errno));
  const char *slash = strrchr(hp, '/');
  snprintf(h->dir, sizeof h->dir, "%.*s", slash ? (int)(slash - hp + 1) : 0, hp);
  char *line = NULL;
  size_t cap = 0;
  long ln = 0, got = -1, want = 0;
  while (st == PF_OK && getline(&line, &cap, f) >= 0) {
    ln++;
    if (memchr(line, '\0', strlen(line) + 1) != line + strlen(line)) break;
    line[strcspn(line, "\r\n")] = '\0';
    if (pf_blank(line) || line[0] == '#') continue;
    if (got < 0) {
      st = parse_record(hp, line, ln, h, err);
      want = h->nseg ? h->nseg : h->nsig;
      if (st == PF_OK && h->nseg) {
        h->seg = calloc((size_t)h->nseg, sizeof *h->seg);
        if (h->seg == NULL) st = pf_error_set(err, PF_ERR_NOMEM, hp, ln, "out of memory");
      }
    } else if (h->nseg) {
      st = parse_segment(hp, line, ln, &h->seg[got], err);
    } else {
      const char *bad = parse_signal(line, &h->sig[got]);
      h->sig[got].line = ln;
      if (bad) st = pf_error_set(err, PF_ERR_PARSE, hp, ln, "malformed signal line: bad %s",
                                 bad);
    }
    got++;
    if (got >= want && got > 0) break;
  }
  free(line);
  int ioerr = ferror(f);
  fclose(f);
  if (st == PF_OK && ioerr) st = pf_error_set(err, PF_ERR_IO, hp, ln, "read error");
  if (st == PF_OK && got < 0) st = pf_error_set(err, PF_ERR_PARSE, hp, ln, "no record line");
  if (st == PF_OK && got < want)
    st = pf_error_set(err, PF_ERR_PARSE, hp, ln, "header lists %ld %s lines, found %ld",
                      want, h->nseg ? "segment" : "signal", got);
  long t = 0;
  for (long g = 0; st == PF_OK && g < h->nseg; g++) {
    h->seg[g].start = t;
    if (h->seg[g].nsamp > LONG_MAX - t)
      st = pf_error_set(err, PF_ERR_INVALID, hp, 0, "the segment lengths add up to more "
                        "than %ld samples", LONG_MAX);
    else t += h->seg[g].nsamp;
  }
  /* the record line's count is the sum of the segments' (0 or none: not given) */
  if (st == PF_OK && h->nseg && h->nsamp > 0 && h->nsamp != t)
    st = pf_error_set(err, PF_ERR_INVALID, hp, 1, "the record line gives %ld samples, its "
                      "segment lines add up to %ld", h->nsamp, t);
  return st;
}

static void free_header(struct wfdb_header *h) {
  if (h == NULL) return;
  free(h->seg);
  free(h);
}

/* 1 when text is a whole non-negative number. */
static int is_number(const char *text) {
  return text && *text && strspn(text, "0123456789") == strlen(text);
}

/* Index of the signal to read: by name or 0-based number, else the first
 * arterial pressure. */
static int pick_signal(const struct wfdb_header *h, const char *want) {
  if (is_number(want)) {
    long k = strtol(want, NULL, 10);
    return k < h->nsig ? (int)k : -1;
  }
  for (int k = 0; want && k < h->nsig; k++)
    if (pf_streq_ci(h->sig[k].name, want)) return k;
  if (want) return -1;
  static const char *const pref[] = {"ABP", "ART", "AOBP", "BP", "RADIAL", "AO"};
  for (size_t p = 0; p < sizeof pref / sizeof pref[0]; p++)
    for (int k = 0; k < h->nsig; k++)
      if (pf_streq_ci(h->sig[k].name, pref[p])) return k;
  return -1;
}

/* Samples in one frame of the file of signal k, and k's sample offset in it. */
static int frame_layout(const struct wfdb_header *h, int k, long *per_frame, long *first) {
  *per_frame = 0;
  *first = -1;
  for (int i = 0; i < h->nsig; i++) {
    if (strcmp(h->sig[i].file, h->sig[k].file) != 0) continue;
    if (h->sig[i].format != h->sig[k].format) return -1;
    if (i == k) *first = *per_frame;
    *per_frame += h->sig[i].spf; /* <= 64 x 1e6: no overflow */
  }
  return 0;
}

/* Bytes per sample of a format (212: 1.5, 310/311: 4/3), 0 when unknown. */
static double format_bytes(int fmt) {
  switch (fmt) {
    case 8: case 80: return 1;
    case 16: case 61: case 160: return 2;
    case 212: return 1.5;
    case 310: case 311: return 4.0 / 3.0;
    case 24: return 3;
    case 32: return 4;
    default: return 0;
  }
}

/* Sign-extends the low `bits` bits of x. */
static long sext(unsigned long x, int bits) {
  unsigned long m = 1ul << (bits - 1);
  x &= (m << 1) - 1;
  return (long)(x ^ m) - (long)m;
}

/* Decodes sample j (0-based in the file's sample stream) of format fmt
 * into *v: 0, 1 for the format's "invalid sample" value, -1 past the end of
 * the data. Format 8 gives the signed difference. */
static int decode(const unsigned char *b, size_t nb, int fmt, size_t j, long *v) {
  size_t g, r;
  unsigned long w0, w1;
  switch (fmt) {
    case 8:
      if (j >= nb) return -1;
      *v = sext(b[j], 8);
      return 0;
    case 80:
      if (j >= nb) return -1;
      *v = (long)b[j] - 128;
      return *v == -128;
    case 16: case 61: case 160:
      if (2 * j + 1 >= nb) return -1;
      w0 = fmt == 61 ? (unsigned long)b[2 * j] << 8 | b[2 * j + 1]
                     : (unsigned long)b[2 * j + 1] << 8 | b[2 * j];
      *v = fmt == 160 ? (long)w0 - 32768 : sext(w0, 16);
      return *v == -32768;
    case 24:
      if (3 * j + 2 >= nb) return -1;
      *v = sext((unsigned long)b[3 * j] | (unsigned long)b[3 * j + 1] << 8 |
                (unsigned long)b[3 * j + 2] << 16, 24);
      return *v == -(1L << 23);
    case 32:
      if (4 * j + 3 >= nb) return -1;
      *v = sext((unsigned long)b[4 * j] | (unsigned long)b[4 * j + 1] << 8 |
                (unsigned long)b[4 * j + 2] << 16 | (unsigned long)b[4 * j + 3] << 24, 32);
      return *v == -(1L << 31);
    case 212: /* two 12-bit samples in 3 bytes; an odd last one in 2 */
      g = 3 * (j / 2);
      if (j % 2 == 0) {
        if (g + 1 >= nb) return -1;
        *v = sext((unsigned long)b[g] | (unsigned long)(b[g + 1] & 0x0F) << 8, 12);
      } else {
        if (g + 2 >= nb) return -1;
        *v = sext((unsigned long)b[g + 2] | (unsigned long)(b[g + 1] & 0xF0) << 4, 12);
      }
      return *v == -2048;
    case 310: /* three 10-bit samples in two little-endian 16-bit words */
    case 311: /* three 10-bit samples in the low 30 bits of a 32-bit word */
      g = 4 * (j / 3);
      r = j % 3;
      if (g + (fmt == 310 ? (r ? 3 : 1) : r + 1) >= nb) return -1;
      w0 = (unsigned long)b[g] | (unsigned long)b[g + 1] << 8;
      w1 = g + 3 < nb ? ((unsigned long)b[g + 2] | (unsigned long)b[g + 3] << 8)
                      : g + 2 < nb ? b[g + 2] : 0;
      if (fmt == 310)
        *v = sext(r == 0 ? w0 >> 1 : r == 1 ? w1 >> 1 : (w0 >> 11) | (w1 >> 11) << 5, 10);
      else
        *v = sext((w0 | w1 << 16) >> (10 * r), 10);
      return *v == -512;
    default:
      return -1;
  }
}

/* Samples of a format that nb bytes hold completely. */
static size_t samples_in(int fmt, size_t nb) {
  switch (fmt) {
    case 212: return 2 * (nb / 3) + (nb % 3 >= 2);
    case 310: return 3 * (nb / 4) + (nb % 4 >= 2);
    case 311: return 3 * (nb / 4) + (nb % 4 >= 2) + (nb % 4 >= 3);
    default: return (size_t)((double)nb / format_bytes(fmt));
  }
}

/* Largest data file part read into memory (a day of a 7-signal 212
 * record at 125 Hz is 260 MB). */
#define WFDB_MAX_DATA_BYTES (512L << 20)

/* Reads bytes [0, max) of the data file into memory (max < 0: the whole
 * file). Refuses what is not a regular file before opening it (a FIFO
 * would block the open) and a part larger than WFDB_MAX_DATA_BYTES. */
static enum pf_status slurp(const char *path, double max, unsigned char **buf,
                            size_t *n, struct pf_error *err) {
  enum pf_status st = regular_file(path, err);
  if (st != PF_OK) return st;
  FILE *f = fopen(path, "rb");
  if (f == NULL)
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  struct stat sb;
  if (fstat(fileno(f), &sb) != 0 || !S_ISREG(sb.st_mode)) {
    fclose(f);
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "not a regular file");
  }
  if (max < 0 || max > (double)sb.st_size) max = (double)sb.st_size;
  if (max > (double)WFDB_MAX_DATA_BYTES) {
    fclose(f);
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "the record needs %.0f bytes of "
                        "this file, more than the %ld MiB limit (read a shorter "
                        "window, record or segment)", max, WFDB_MAX_DATA_BYTES >> 20);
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

/* Pressure scale (to mmHg) of a units string, 0 when not a pressure. */
static double pressure_scale(const char *units) {
  static const char *const names[] = {"mmHg", "kPa", "Pa", "cmH2O"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (pf_streq_ci(units, names[i]))
      return pf_unit_find(names[i])->to_si / PF_PA_PER_MMHG;
  return 0;
}

/* What to extract and how. */
struct want {
  long f0, f1;        /* frames [f0, f1) of this (segment) record */
  long sample0;       /* record sample number of frame 0 (messages) */
  int digital;        /* 1: push digital values (tests), 0: mmHg */
  double t0_s;        /* time of frame 0 in the whole record */
};

/* Decodes frames [w->f0, w->f1) of signal k of h into s. */
static enum pf_status extract(const char *hp, const struct wfdb_header *h, int k,
                              const struct want *w, struct pf_series *s,
                              struct pf_error *err) {
  const struct wfdb_signal *g = &h->sig[k];
  char dp[4096 + WFDB_NAME_MAX + 2];
  snprintf(dp, sizeof dp, "%s%s", h->dir, g->file);
  long per_frame, first;
  if (frame_layout(h, k, &per_frame, &first) != 0)
    return pf_error_set(err, PF_ERR_INVALID, dp, 0, "mixed formats in one file");
  double scale = w->digital ? 1 : pressure_scale(g->units);
  double bps = format_bytes(g->format);
  long last = h->nsamp >= 0 ? h->nsamp : -1;
  if (w->f1 >= 0 && (last < 0 || w->f1 < last)) last = w->f1;
  double need = last < 0 ? -1
                         : (double)g->offset +
                               bps * (double)per_frame * ((double)last + (double)g->skew + 1) + 4;
  unsigned char *buf = NULL;
  size_t nb = 0;
  enum pf_status st = slurp(dp, need, &buf, &nb, err);
  if (st != PF_OK) return st;
  if ((size_t)g->offset > nb) {
    free(buf);
    return pf_error_set(err, PF_ERR_PARSE, dp, 0, "byte offset %ld of signal '%s' is "
                        "past the end of the data (%zu bytes)", g->offset, g->name, nb);
  }
  const unsigned char *b = buf + g->offset;
  nb -= (size_t)g->offset;
  long avail = (long)(samples_in(g->format, nb) / (size_t)per_frame), frames = avail;
  if (last >= 0 && last > avail) {
    free(buf);
    return pf_error_set(err, PF_ERR_PARSE, dp, 0, "data ends at frame %ld; the header "
                        "says %ld frames", avail + 1, h->nsamp);
  }
  if (last >= 0) frames = last;
  if (frames > avail - g->skew) frames = avail - g->skew; /* skewed: the data ends first */
  long f1 = w->f1 >= 0 && w->f1 < frames ? w->f1 : frames;
  long acc = g->initval; /* format 8: the running value */
  for (long fr = 0; st == PF_OK && fr < f1; fr++)
    for (long m = 0; st == PF_OK && m < g->spf; m++) {
      long v;
      size_t j = (size_t)(fr + g->skew) * (size_t)per_frame + (size_t)first + (size_t)m;
      long sample = w->sample0 + fr * g->spf + m + 1;
      int r = decode(b, nb, g->format, j, &v);
      if (g->format == 8 && r == 0) v = acc += v;
      if (fr < w->f0) continue;
      if (r < 0) {
        st = pf_error_set(err, PF_ERR_PARSE, dp, 0, "sample %ld: data file too short", sample);
        break;
      }
      if (r > 0 && !w->digital) {
        st = pf_error_set(err, PF_ERR_INVALID, dp, 0, "sample %ld (t = %.3f s) of %s is "
                          "marked invalid (no signal)", sample,
                          w->t0_s + (double)(fr * g->spf + m) / (h->fs_hz * (double)g->spf),
                          g->name);
        break;
      }
      double p = w->digital ? (double)v : ((double)v - g->baseline) / g->gain * scale;
      if (!w->digital && !(fabs(p) <= WFDB_MAX_PHYS_MMHG)) {
        st = pf_error_set(err, PF_ERR_INVALID, hp, g->line, "signal '%s': gain %g and "
                          "baseline %g scale sample %ld (digital %ld) to %g mmHg: the gain "
                          "or ADC zero field is wrong", g->name, g->gain, g->baseline,
                          sample, v, p);
        break;
      }
      if (pf_series_push(s, 0, p, sample) != PF_OK)
        st = pf_error_set(err, PF_ERR_NOMEM, dp, 0, "out of memory");
    }
  free(buf);
  return st;
}

/* Lists the signal names of h into buf for messages. */
static void list_names(const struct wfdb_header *h, char *buf, size_t size) {
  buf[0] = '\0';
  for (int k = 0; k < h->nsig; k++) {
    size_t len = strlen(buf);
    snprintf(buf + len, size - len, "%s%s (%d)", k ? ", " : "", h->sig[k].name, k);
  }
}

/* Checks signal k of h for reading: a pressure (unless digital) in a
 * supported format. */
static enum pf_status check_signal(const char *hp, const struct wfdb_header *h, int k,
                                   int digital, int same_folder, struct pf_error *err) {
  const struct wfdb_signal *g = &h->sig[k];
  if (same_folder && strchr(g->file, '/') != NULL)
    return pf_error_set(err, PF_ERR_INVALID, hp, g->line, "data file '%s' is outside the "
                        "header's folder: refused in a batch folder, as a manifest's ../ is "
                        "(inspect or fit the record on its own)", g->file);
  if (g->format == 508 || g->format == 516 || g->format == 524)
    return pf_error_set(err, PF_ERR_INVALID, hp, g->line, "signal '%s': WFDB format %d "
                        "is FLAC-compressed, which pulsefit does not read; convert the "
                        "record first (e.g. wfdb's `xform -f 16`)", g->name, g->format);
  if (format_bytes(g->format) == 0)
    return pf_error_set(err, PF_ERR_INVALID, hp, g->line, "signal '%s': WFDB format %d "
                        "is not supported (8, 16, 61, 80, 160, 212, 310, 311, 24, 32 are)",
                        g->name, g->format);
  if (!digital && pressure_scale(g->units) == 0)
    return pf_error_set(err, PF_ERR_INVALID, hp, 0, "signal '%s' is in '%s', not a "
                        "pressure unit", g->name, g->units);
  return PF_OK;
}

/* Frame range [*f0, *f1) of the window from_s..to_s at fs (f1 -1: the end). */
static void window_frames(const struct pf_read_opts *o, double fs, long *f0, long *f1) {
  *f0 = o->from_s > 0 ? (long)ceil(o->from_s * fs - 1e-6) : 0;
  *f1 = o->to_s > 0 ? (long)floor(o->to_s * fs + 1e-6) + 1 : -1;
}

/* A segment's header h (at sp) agrees with the master header m (at hp):
 * not a multi-segment record itself (nested, or a loop back to m), the
 * master's frame rate, and the length the master gives it. */
static enum pf_status check_segment(const char *hp, const char *sp,
                                    const struct wfdb_header *m,
                                    const struct wfdb_segment *seg,
                                    const struct wfdb_header *h, struct pf_error *err) {
  if (h->nseg)
    return pf_error_set(err, PF_ERR_INVALID, sp, 0, "segment %s of %s is itself a "
                        "multi-segment record (nested records are not read)", seg->name, hp);
  if (fabs(h->fs_hz - m->fs_hz) > 1e-9 * m->fs_hz)
    return pf_error_set(err, PF_ERR_INVALID, sp, 0, "segment %s is sampled at %g Hz, its "
                        "record %s at %g Hz", seg->name, h->fs_hz, hp, m->fs_hz);
  if (h->nsamp > 0 && h->nsamp != seg->nsamp)
    return pf_error_set(err, PF_ERR_INVALID, sp, 0, "segment %s has %ld samples, its "
                        "record %s gives it %ld", seg->name, h->nsamp, hp, seg->nsamp);
  return PF_OK;
}

/* Reads a multi-segment record (master header m) into s. */
static enum pf_status read_multi(const char *hp, const struct pf_read_opts *o,
                                 const struct wfdb_header *m, int digital,
                                 struct pf_series *s, struct pf_error *err) {
  long f0, f1;
  window_frames(o, m->fs_hz, &f0, &f1);
  long total = m->nseg ? m->seg[m->nseg - 1].start + m->seg[m->nseg - 1].nsamp : 0;
  if (f1 < 0 || f1 > total) f1 = total;
  if (f0 >= f1)
    return pf_error_set(err, PF_ERR_INVALID, hp, 0, "--from %g s --to %g s selects no "
                        "samples (the record spans 0-%g s)", o->from_s, o->to_s,
                        (double)total / m->fs_hz);
  /* the signal's name: from the layout segment (variable layout) or the
   * first segment with a header (fixed layout) */
  struct wfdb_header *h = calloc(1, sizeof *h);
  if (h == NULL) return pf_error_set(err, PF_ERR_NOMEM, hp, 0, "out of memory");
  char name[64] = "";
  char sp[4096 + WFDB_NAME_MAX + 8];
  enum pf_status st = PF_OK;
  for (long g = 0; g < m->nseg && name[0] == '\0' && st == PF_OK; g++) {
    if (strcmp(m->seg[g].name, "~") == 0) continue;
    if (m->seg[g].nsamp != 0 && g > 0 && m->seg[0].nsamp == 0) continue;
    snprintf(sp, sizeof sp, "%s%s.hea", m->dir, m->seg[g].name);
    st = read_header_file(sp, h, err);
    if (st == PF_OK && h->nseg)
      st = check_segment(hp, sp, m, &m->seg[g], h, err);
    int k = st == PF_OK ? pick_signal(h, o->signal) : -1;
    if (st == PF_OK && k < 0) {
      char names[512];
      list_names(h, names, sizeof names);
      st = pf_error_set(err, PF_ERR_INVALID, sp, 0, "no signal %s%s%s (signals: %s; "
                        "choose one with --signal NAME or NUMBER)",
                        o->signal ? "'" : "an arterial pressure", o->signal ? o->signal : "",
                        o->signal ? "'" : "", names);
    }
    if (st == PF_OK) snprintf(name, sizeof name, "%s", h->sig[k].name);
    free(h->seg);
    h->seg = NULL;
  }
  if (st == PF_OK && name[0] == '\0')
    st = pf_error_set(err, PF_ERR_INVALID, hp, 0, "no segment header names a signal");
  double rate = 0;
  for (long g = 0; g < m->nseg && st == PF_OK; g++) {
    const struct wfdb_segment *seg = &m->seg[g];
    long a = seg->start, e = seg->start + seg->nsamp;
    if (seg->nsamp == 0 || e <= f0 || a >= f1) continue; /* outside: not opened */
    double ta = (double)(a > f0 ? a : f0) / m->fs_hz, te = (double)(e < f1 ? e : f1) / m->fs_hz;
    if (strcmp(seg->name, "~") == 0) {
      st = pf_error_set(err, PF_ERR_INVALID, hp, 0, "the window includes a gap of the "
                        "record (a '~' segment, t = %.3f-%.3f s): choose --from/--to "
                        "around it", ta, te);
      break;
    }
    snprintf(sp, sizeof sp, "%s%s.hea", m->dir, seg->name);
    st = read_header_file(sp, h, err);
    if (st == PF_OK) st = check_segment(hp, sp, m, seg, h, err);
    if (st != PF_OK) break;
    int k = -1;
    for (int i = 0; i < h->nsig; i++)
      if (strcmp(h->sig[i].name, name) == 0) k = i;
    if (k < 0) {
      st = pf_error_set(err, PF_ERR_INVALID, sp, 0, "signal '%s' is not recorded in "
                        "segment %s (t = %.3f-%.3f s): choose --from/--to outside it",
                        name, seg->name, ta, te);
      break;
    }
    st = check_signal(sp, h, k, digital, o->same_folder, err);
    double r = h->fs_hz * (double)h->sig[k].spf;
    if (st == PF_OK && rate > 0 && fabs(r - rate) > 1e-9 * rate)
      st = pf_error_set(err, PF_ERR_INVALID, sp, 0, "signal '%s' is sampled at %g Hz "
                        "here, %g Hz before", name, r, rate);
    if (st != PF_OK) break;
    rate = r;
    if (h->nsamp < 0) h->nsamp = seg->nsamp;
    struct want w = {f0 > a ? f0 - a : 0, f1 < e ? f1 - a : seg->nsamp, a * h->sig[k].spf,
                     digital, (double)a / m->fs_hz};
    if (s->n == 0) s->t0_s = (double)(a + w.f0) / m->fs_hz;
    st = extract(sp, h, k, &w, s, err);
    if (st == PF_OK) s->rate_hz = rate;
    free(h->seg);
    h->seg = NULL;
  }
  free(h->seg); /* a segment header that failed (a nested record) keeps its table */
  free(h);
  snprintf(s->signal, sizeof s->signal, "%s", name);
  return st;
}

/* The reader behind pf_read_wfdb_series and pf_wfdb_read_digital. */
static enum pf_status read_record(const char *path, const struct pf_read_opts *o,
                                  int digital, struct pf_series *s, struct pf_error *err) {
  struct wfdb_header *h = calloc(1, sizeof *h);
  char hp[4096], names[512];
  if (h == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  if (strlen(path) + 5 > sizeof hp) {
    free(h);
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "path longer than %zu characters",
                        sizeof hp - 5);
  }
  header_path(path, hp, sizeof hp);
  enum pf_status st = read_header_file(hp, h, err);
  s->by_sample = 1;
  if (st == PF_OK && h->nseg) {
    st = read_multi(hp, o, h, digital, s, err);
    free_header(h);
    return st;
  }
  int k = st == PF_OK ? pick_signal(h, o->signal) : -1;
  if (st == PF_OK && k < 0) {
    list_names(h, names, sizeof names);
    st = pf_error_set(err, PF_ERR_INVALID, hp, 0, "no signal %s%s%s (signals: %s; "
                      "choose one with --signal NAME or NUMBER)", o->signal ? "'" : "an arterial "
                      "pressure", o->signal ? o->signal : "", o->signal ? "'" : "", names);
  }
  if (st == PF_OK) st = check_signal(hp, h, k, digital, o->same_folder, err);
  if (st == PF_OK) {
    s->rate_hz = h->fs_hz * (double)h->sig[k].spf;
    snprintf(s->signal, sizeof s->signal, "%s", h->sig[k].name);
    struct want w = {0, -1, 0, digital, 0};
    st = extract(hp, h, k, &w, s, err);
  }
  free_header(h);
  return st;
}

enum pf_status pf_read_wfdb_series(const char *path, const struct pf_read_opts *o,
                                   struct pf_series *s, struct pf_input_report *rep,
                                   struct pf_error *err) {
  (void)rep;
  return read_record(path, o, 0, s, err);
}

enum pf_status pf_wfdb_read_digital(const char *path, const struct pf_read_opts *o,
                                    struct pf_series *s, struct pf_error *err) {
  return read_record(path, o, 1, s, err);
}

/* Appends "NAME SHA\n" (or "NAME absent\n") of file path to the text. */
static enum pf_status hash_line(const char *path, const char *name, char **text, size_t *len,
                                struct pf_error *err) {
  char h[PF_SHA256_HEX] = "absent";
  struct stat sb;
  if (stat(path, &sb) == 0) {
    enum pf_status st = regular_file(path, err);
    if (st == PF_OK) st = pf_sha256_file(path, h, err);
    if (st != PF_OK) return st;
  }
  size_t add = strlen(name) + strlen(h) + 2;
  char *t = realloc(*text, *len + add + 1);
  if (t == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  snprintf(t + *len, add + 1, "%s %s\n", name, h);
  *text = t;
  *len += add;
  return PF_OK;
}

/* Adds the header at hp and each distinct data file it names. */
static enum pf_status hash_single(const char *hp, const char *name, char **text, size_t *len,
                                  struct pf_error *err) {
  enum pf_status st = hash_line(hp, name, text, len, err);
  struct wfdb_header *h = calloc(1, sizeof *h);
  if (h == NULL) return pf_error_set(err, PF_ERR_NOMEM, hp, 0, "out of memory");
  if (st == PF_OK) st = read_header_file(hp, h, err);
  for (int k = 0; st == PF_OK && k < h->nsig; k++) {
    int seen = 0;
    for (int i = 0; i < k; i++) seen |= strcmp(h->sig[i].file, h->sig[k].file) == 0;
    if (seen) continue;
    char dp[4096 + WFDB_NAME_MAX + 2];
    snprintf(dp, sizeof dp, "%s%s", h->dir, h->sig[k].file);
    st = hash_line(dp, h->sig[k].file, text, len, err);
  }
  free_header(h);
  return st;
}

enum pf_status pf_wfdb_sha256(const char *path, char hex[65], struct pf_error *err) {
  char hp[4096];
  if (strlen(path) + 5 > sizeof hp)
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "path too long");
  header_path(path, hp, sizeof hp);
  struct wfdb_header *m = calloc(1, sizeof *m);
  if (m == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  char *text = NULL;
  size_t len = 0;
  enum pf_status st = read_header_file(hp, m, err);
  if (st == PF_OK && m->nseg == 0) st = hash_single(hp, "record", &text, &len, err);
  if (st == PF_OK && m->nseg) {
    st = hash_line(hp, "master", &text, &len, err);
    for (long g = 0; st == PF_OK && g < m->nseg; g++) {
      if (strcmp(m->seg[g].name, "~") == 0) continue;
      char sp[4096 + WFDB_NAME_MAX + 8];
      snprintf(sp, sizeof sp, "%s%s.hea", m->dir, m->seg[g].name);
      struct stat sb;
      st = stat(sp, &sb) == 0 ? hash_single(sp, m->seg[g].name, &text, &len, err)
                              : hash_line(sp, m->seg[g].name, &text, &len, err);
    }
  }
  if (st == PF_OK) pf_sha256_buffer(text ? text : "", len, hex);
  free(text);
  free_header(m);
  return st;
}
