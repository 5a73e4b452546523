/* textfile.h: refusing input files that are not text (internal; used by
 * the CSV reader and the parameter-file reader). textfile.c. */
#ifndef PULSEFIT_TEXTFILE_H
#define PULSEFIT_TEXTFILE_H

#include <stdio.h>

#include "pulsefit/status.h"

/* Refuses, before a line is read, a file that is not text: a UTF-16
 * byte-order mark, or a NUL byte in the first 4 KiB (binary data, UTF-16
 * without a mark, a zero-filled or sparse file, which would otherwise be
 * read as one endless line). `what` ends the message ("not a text file").
 * Leaves f at its start. Returns PF_ERR_PARSE with the line in err. */
enum pf_status pf_text_check(FILE *f, const char *path, const char *what,
                             struct pf_error *err);

#endif
