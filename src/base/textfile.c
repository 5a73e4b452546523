/* textfile.c: refusing input files that are not text (textfile.h). */
#include <string.h>

#include "base/textfile.h"

enum pf_status pf_text_check(FILE *f, const char *path, const char *what,
                             struct pf_error *err) {
  unsigned char buf[4096];
  size_t n = fread(buf, 1, sizeof buf, f);
  rewind(f);
  if (n >= 2 && ((buf[0] == 0xFF && buf[1] == 0xFE) || (buf[0] == 0xFE && buf[1] == 0xFF)))
    return pf_error_set(err, PF_ERR_PARSE, path, 1, "UTF-16 text (byte-order mark "
                        "%02X %02X): save the file as UTF-8 or ASCII", buf[0], buf[1]);
  const unsigned char *z = memchr(buf, 0, n);
  if (z == NULL) return PF_OK;
  long line = 1;
  for (const unsigned char *c = buf; c < z; c++) line += *c == '\n';
  return pf_error_set(err, PF_ERR_PARSE, path, line, "binary data (a NUL byte at "
                      "byte %zu): %s", (size_t)(z - buf) + 1, what);
}
