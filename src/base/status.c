/* status.c: status names and the error record (include/pulsefit/status.h). */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "pulsefit/status.h"

/* Keeps a diagnostic on one line: control characters (a newline inside a
 * quoted CSV cell or a file name, a carriage return, ...) become '?'. */
static void one_line(char *s) {
  for (; *s; s++)
    if ((unsigned char)*s < 0x20 || *s == 0x7f) *s = '?';
}

enum pf_status pf_error_set(struct pf_error *err, enum pf_status status,
                            const char *file, long line, const char *fmt, ...) {
  if (err == NULL) return status;
  if (file != NULL && file != err->file)
    snprintf(err->file, sizeof err->file, "%s", file);
  else if (file == NULL)
    err->file[0] = '\0';
  err->line = line;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(err->msg, sizeof err->msg, fmt, ap);
  va_end(ap);
  one_line(err->msg);
  return status;
}

void pf_error_clear(struct pf_error *err) {
  if (err != NULL) memset(err, 0, sizeof *err);
}

char *pf_error_format(const struct pf_error *err, char *buf, size_t size) {
  if (size == 0) return buf;
  if (err->file[0] != '\0' && err->line > 0)
    snprintf(buf, size, "%s:%ld: %s", err->file, err->line, err->msg);
  else if (err->file[0] != '\0')
    snprintf(buf, size, "%s: %s", err->file, err->msg);
  else
    snprintf(buf, size, "%s", err->msg);
  one_line(buf);
  return buf;
}

const char *pf_status_string(enum pf_status status) {
  switch (status) {
    case PF_OK: return "ok";
    case PF_ERR_NOMEM: return "out of memory";
    case PF_ERR_IO: return "input/output error";
    case PF_ERR_PARSE: return "parse error";
    case PF_ERR_INVALID: return "invalid input";
    case PF_ERR_DOMAIN: return "model domain error";
    case PF_ERR_NOCONV: return "did not converge";
    case PF_ERR_INTERNAL: return "internal error";
  }
  return "unknown status";
}
