/* spool.c: a text stream copied once into a private temporary file
 * (spool.h). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "io/spool.h"

#define SPOOL_MAX_BYTES (512L << 20) /* a piped recording is read up to 512 MiB */

enum pf_status pf_spool_stream(const char *path, char *tmp, size_t size, struct pf_error *err) {
  FILE *in = fopen(path, "rb");
  if (in == NULL)
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  const char *dir = getenv("TMPDIR");
  snprintf(tmp, size, "%s/pulsefit-in-XXXXXX", dir && *dir ? dir : "/tmp");
  int fd = mkstemp(tmp);
  FILE *out = fd >= 0 ? fdopen(fd, "wb") : NULL;
  if (out == NULL) {
    if (fd >= 0) close(fd);
    fclose(in);
    tmp[0] = '\0';
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot make a temporary copy of the "
                        "stream: %s", strerror(errno));
  }
  char buf[65536];
  size_t got;
  long total = 0;
  enum pf_status st = PF_OK;
  while (st == PF_OK && (got = fread(buf, 1, sizeof buf, in)) > 0) {
    if (total == 0 && memchr(buf, '\0', got) != NULL)
      st = pf_error_set(err, PF_ERR_PARSE, path, 1, "binary data (a NUL byte): not a text "
                        "file");
    total += (long)got;
    if (st == PF_OK && total > SPOOL_MAX_BYTES)
      st = pf_error_set(err, PF_ERR_INVALID, path, 0, "the stream is longer than %ld MiB",
                        SPOOL_MAX_BYTES >> 20);
    if (st == PF_OK && fwrite(buf, 1, got, out) != got)
      st = pf_error_set(err, PF_ERR_IO, path, 0, "cannot copy the stream: %s", strerror(errno));
  }
  if (st == PF_OK && ferror(in)) st = pf_error_set(err, PF_ERR_IO, path, 0, "read error");
  fclose(in);
  if (fclose(out) != 0 && st == PF_OK)
    st = pf_error_set(err, PF_ERR_IO, path, 0, "cannot copy the stream: %s", strerror(errno));
  return st;
}

