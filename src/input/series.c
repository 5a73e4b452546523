/* series.c: the bottom of the input layer (input/series.h): the raw
 * series a format reader fills, number and text helpers for the readers,
 * and the warnings of an input report. Calls nothing else in the layer. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "input/series.h"
#include "base/util.h"

enum pf_status pf_series_push(struct pf_series *s, double t_s, double p_mmhg,
                              long line) {
  if (s->n == s->cap) {
    /* The three arrays grow alike: each from the same capacity. */
    size_t ct = s->cap, cp = s->cap, cl = s->cap;
    if ((s->t_s != NULL && pf_grow(&s->t_s, &ct, s->n + 1, sizeof *s->t_s) != 0) ||
        pf_grow(&s->p_mmhg, &cp, s->n + 1, sizeof *s->p_mmhg) != 0 ||
        pf_grow(&s->line, &cl, s->n + 1, sizeof *s->line) != 0)
      return PF_ERR_NOMEM;
    s->cap = cp;
  }
  if (s->t_s != NULL) s->t_s[s->n] = t_s;
  s->p_mmhg[s->n] = p_mmhg;
  s->line[s->n] = line;
  s->n++;
  return PF_OK;
}

void pf_series_clear(struct pf_series *s) {
  free(s->t_s);
  free(s->p_mmhg);
  free(s->line);
  memset(s, 0, sizeof *s);
}

int pf_blank(const char *text) {
  while (*text == ' ' || *text == '\t' || *text == '\r' || *text == '\n') text++;
  return *text == '\0';
}

int pf_row_is_header(size_t n, const char *const *f, int decimal_comma) {
  double v;
  for (size_t i = 0; i < n; i++)
    if (!pf_blank(f[i]) && pf_parse_number(f[i], decimal_comma, &v) != 0) return 1;
  return 0;
}

int pf_parse_number(const char *text, int decimal_comma, double *out) {
  char buf[128];
  while (*text == ' ' || *text == '\t') text++;
  size_t len = strlen(text);
  while (len > 0 && (text[len - 1] == ' ' || text[len - 1] == '\t' ||
                     text[len - 1] == '\r'))
    len--;
  if (len == 0 || len >= sizeof buf) return -1;
  memcpy(buf, text, len);
  buf[len] = '\0';
  if (decimal_comma) {
    char *c = strchr(buf, ',');
    if (c != NULL && strchr(c + 1, ',') == NULL) *c = '.';
  }
  if (strpbrk(buf, "xXpP") != NULL) return -1; /* decimal only: strtod takes hex (0x57) */
  char *end = NULL;
  errno = 0;
  double v = strtod(buf, &end);
  if (end == buf || *end != '\0' || errno == ERANGE || !isfinite(v)) return -1;
  *out = v;
  return 0;
}

int pf_streq_ci(const char *a, const char *b) {
  for (; *a && *b; a++, b++)
    if (tolower((unsigned char)*a) != tolower((unsigned char)*b)) return 0;
  return *a == *b;
}

int pf_contains_ci(const char *hay, const char *needle) {
  size_t n = strlen(needle);
  for (; *hay; hay++) {
    size_t i = 0;
    while (i < n && hay[i] &&
           tolower((unsigned char)hay[i]) == tolower((unsigned char)needle[i]))
      i++;
    if (i == n) return 1;
  }
  return n == 0;
}

void pf_report_warn(struct pf_input_report *rep, unsigned flag, const char *fmt,
                    ...) {
  if (rep == NULL) return;
  rep->warnings |= flag;
  if (rep->n_warnings >= PF_MAX_WARNINGS) return;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(rep->warning[rep->n_warnings++], PF_WARNING_TEXT_MAX, fmt, ap);
  va_end(ap);
}
