/* csv_io.c: the libcsv adapter. Every CSV field pulsefit writes goes
 * through here; text that needs quoting is quoted by csv_fwrite. The CSV
 * readers of the input layer use libcsv's parser through this file too. */
#include <math.h>
#include <string.h>

#include <csv.h>

#include "pulsefit/output.h"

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
