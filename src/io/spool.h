/* spool.h: a text stream read once (internal). A text input given as a
 * pipe (`<(cat f.csv)`, /dev/stdin) can be read only once, but format
 * detection and the readers each open it (and the text check rewinds):
 * its bytes are copied once into a private temporary file that they then
 * read. Used by the recording reader (input) and batch's --manifest -.
 * spool.c. */
#ifndef PULSEFIT_IO_SPOOL_H
#define PULSEFIT_IO_SPOOL_H

#include <stddef.h>

#include "pulsefit/status.h"

/* Copies the stream at path ("/dev/stdin", a FIFO) into a new file under
 * $TMPDIR (or /tmp) whose name goes into tmp (size bytes; "" when none was
 * made): at most 512 MiB, refused at a NUL byte in its first block (not
 * text). The caller unlinks tmp. err names path. */
enum pf_status pf_spool_stream(const char *path, char *tmp, size_t size, struct pf_error *err);

#endif
