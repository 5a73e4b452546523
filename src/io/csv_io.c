/* csv_io.c: the libcsv adapter. Every CSV field pulsefit writes goes
 * through here; text that needs quoting is quoted by csv_fwrite. The CSV
 * readers of the input layer use libcsv's parser through this file too. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <csv.h>

#include "base/textfile.h"
#include "base/util.h"
#include "io/csvio.h"
#include "io/output.h"

/* 1 when text must be quoted: separators, quotes, line ends, edge spaces. */
static int needs_quotes(const char *text) {
  size_t n = strlen(text);
  if (n == 0) return 0;
  if (text[0] == ' ' || text[n - 1] == ' ') return 1;
  return strpbrk(text, ",\"\r\n\t;") != NULL;
}

void pf_csv_put_text(FILE *f, const char *text, int first) {
  if (!first) fputc(',', f);
  if (needs_quotes(text))
    csv_fwrite(f, text, strlen(text));
  else
    fputs(text, f);
}

void pf_csv_put_number(FILE *f, double v, int first) {
  if (!first) fputc(',', f);
  if (isfinite(v)) fprintf(f, "%.10g", v);
}

void pf_csv_end_row(FILE *f) { fputc('\n', f); }

/* ---- Reader ---------------------------------------------------------- */


/* State of one pf_csv_read: the fields of the row being built. */
struct reader {
  char *buf;            /* the row's fields, each NUL-terminated */
  size_t len, cap;      /* bytes used / allocated in buf */
  size_t *off;          /* start of each field in buf */
  const char **fields;  /* pointers handed to the callback */
  size_t n, cap_f;      /* fields in the row / allocated */
  long line;            /* line being fed */
  int nomem;            /* an allocation failed */
  enum pf_status stop;  /* what the callback returned, PF_OK to go on */
  pf_csv_row_fn row;    /* user callback */
  void *user;           /* its data */
  struct pf_error *err; /* where errors go */
  const char *path;     /* the file, for messages */
};

/* libcsv field callback: appends the field to the row. */
static void on_field(void *s, size_t len, void *data) {
  struct reader *r = data;
  if (r->nomem || r->stop != PF_OK) return;
  size_t cap_f = r->cap_f;
  if (pf_grow(&r->buf, &r->cap, r->len + len + 1, 1) != 0 ||
      pf_grow(&r->off, &cap_f, r->n + 1, sizeof *r->off) != 0) {
    r->nomem = 1;
    return;
  }
  if (cap_f != r->cap_f) {
    size_t c2 = r->cap_f;
    if (pf_grow(&r->fields, &c2, cap_f, sizeof *r->fields) != 0) {
      r->nomem = 1;
      return;
    }
    r->cap_f = cap_f;
  }
  if (len > 0) memcpy(r->buf + r->len, s, len);
  r->buf[r->len + len] = '\0';
  r->off[r->n++] = r->len;
  r->len += len + 1;
}

/* libcsv row callback: hands the row to the user and resets it. */
static void on_row(int c, void *data) {
  (void)c;
  struct reader *r = data;
  if (!r->nomem && r->stop == PF_OK && r->n > 0) {
    for (size_t i = 0; i < r->n; i++) r->fields[i] = r->buf + r->off[i];
    r->stop = r->row(r->user, r->line, r->n, r->fields, r->err);
  }
  r->n = 0;
  r->len = 0;
}

static int space_only(unsigned char c) { return c == CSV_SPACE; }
static int space_or_tab(unsigned char c) { return c == CSV_SPACE || c == CSV_TAB; }

/* Feeds f to the parser line by line so each row knows its line. */
static enum pf_status feed(struct csv_parser *p, FILE *f, int skip_hash,
                           struct reader *r) {
  char *line = NULL;
  size_t cap = 0;
  ssize_t got;
  enum pf_status st = PF_OK;
  while (st == PF_OK && (got = getline(&line, &cap, f)) >= 0) {
    r->line++;
    if (skip_hash && r->n == 0 && got > 0 && line[0] == '#') continue;
    if (memchr(line, '\0', (size_t)got) != NULL) {
      st = r->stop = pf_error_set(r->err, PF_ERR_PARSE, r->path, r->line,
                                  "binary data (a NUL byte): not a text file");
      break;
    }
    if (csv_parse(p, line, (size_t)got, on_field, on_row, r) != (size_t)got)
      st = csv_error(p) == CSV_ENOMEM ? PF_ERR_NOMEM : PF_ERR_PARSE;
    if (r->nomem) st = PF_ERR_NOMEM;
    if (r->stop != PF_OK) st = r->stop;
  }
  free(line);
  if (st == PF_OK && ferror(f)) st = PF_ERR_IO;
  return st;
}

/* Opens path for reading and refuses a file that is not text
 * (pf_text_check). *out is NULL on failure. */
static enum pf_status open_text(const char *path, FILE **out, struct pf_error *err) {
  *out = NULL;
  FILE *f = fopen(path, "rb");
  if (f == NULL)
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  enum pf_status chk = pf_text_check(f, path, "not a text file", err);
  if (chk != PF_OK) {
    fclose(f);
    return chk;
  }
  *out = f;
  return PF_OK;
}

/* The reader: quoting 1 = CSV quotes, 0 = none (the quote character is set
 * to NUL, which feed() refuses before the parser sees it). */
static enum pf_status read_impl(const char *path, char delim, int skip_hash, int quoting,
                                pf_csv_row_fn row, void *user, struct pf_error *err) {
  FILE *f = NULL;
  enum pf_status chk = open_text(path, &f, err);
  if (chk != PF_OK) return chk;
  struct csv_parser p;
  if (csv_init(&p, CSV_STRICT | CSV_STRICT_FINI | CSV_APPEND_NULL) != 0) {
    fclose(f);
    return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  }
  csv_set_delim(&p, (unsigned char)delim);
  if (!quoting) csv_set_quote(&p, '\0');
  csv_set_space_func(&p, delim == '\t' ? space_only : space_or_tab);
  struct reader r = {0};
  r.row = row;
  r.user = user;
  r.err = err;
  r.path = path;
  enum pf_status st = feed(&p, f, skip_hash, &r);
  if (st == PF_OK && csv_fini(&p, on_field, on_row, &r) != 0)
    st = PF_ERR_PARSE;
  if (st == PF_OK && r.nomem) st = PF_ERR_NOMEM;
  if (st == PF_OK) st = r.stop;
  if (st == PF_ERR_PARSE && r.stop == PF_OK)
    pf_error_set(err, st, path, r.line, "malformed CSV (unbalanced quotes?)");
  else if (st == PF_ERR_NOMEM && r.stop == PF_OK)
    pf_error_set(err, st, path, r.line, "out of memory");
  else if (st == PF_ERR_IO && r.stop == PF_OK)
    pf_error_set(err, st, path, r.line, "read error");
  csv_free(&p);
  free(r.buf);
  free(r.off);
  free(r.fields);
  fclose(f);
  return st;
}

enum pf_status pf_csv_read(const char *path, char delim, int skip_hash,
                           pf_csv_row_fn row, void *user, struct pf_error *err) {
  return read_impl(path, delim, skip_hash, 1, row, user, err);
}

enum pf_status pf_csv_read_unquoted(const char *path, char delim, pf_csv_row_fn row,
                                    void *user, struct pf_error *err) {
  return read_impl(path, delim, 0, 0, row, user, err);
}

/* Counts c in line outside double quotes. */
static long count_outside_quotes(const char *line, char c) {
  long n = 0;
  int q = 0;
  for (const char *s = line; *s != '\0'; s++) {
    if (*s == '"') q = !q;
    else if (*s == c && !q) n++;
  }
  return n;
}

enum pf_status pf_csv_detect_delim(const char *path, char *delim,
                                   struct pf_error *err) {
  FILE *f = NULL;
  enum pf_status chk = open_text(path, &f, err);
  if (chk != PF_OK) return chk;
  static const char cand[3] = {'\t', ';', ','};
  long first[3] = {-1, -1, -1};
  int consistent[3] = {1, 1, 1}, lines = 0;
  char *line = NULL;
  size_t cap = 0;
  while (lines < 8 && getline(&line, &cap, f) >= 0) {
    line[strcspn(line, "\r\n")] = '\0';
    if (line[0] == '\0' || line[0] == '#') continue;
    for (int k = 0; k < 3; k++) {
      long n = count_outside_quotes(line, cand[k]);
      if (first[k] < 0) first[k] = n;
      else if (n != first[k]) consistent[k] = 0;
    }
    lines++;
  }
  free(line);
  fclose(f);
  *delim = ',';
  for (int k = 0; k < 3; k++)
    if (consistent[k] && first[k] > 0) {
      *delim = cand[k];
      return PF_OK;
    }
  /* Inconsistent counts (e.g. a ragged header): take the most frequent. */
  long best = 0;
  for (int k = 0; k < 3; k++)
    if (first[k] > best) { best = first[k]; *delim = cand[k]; }
  return PF_OK;
}
