/* csvio.h: the streaming CSV reader over libcsv (implemented in csv_io.c,
 * the only file that includes <csv.h>). Rows are delivered one at a time to
 * a callback with their 1-based line number; fields are NUL-terminated,
 * with surrounding spaces trimmed and quotes removed. */
#ifndef PULSEFIT_CSVIO_H
#define PULSEFIT_CSVIO_H

#include <stddef.h>

#include "pulsefit/status.h"

/* Called once per row. line is the 1-based line the row ends on; fields[i]
 * (i < n_fields) are NUL-terminated and valid only during the call. Returns
 * PF_OK to go on; anything else stops the read, and pf_csv_read returns it
 * (the callback fills err itself). A blank line is not delivered. */
typedef enum pf_status (*pf_csv_row_fn)(void *user, long line, size_t n_fields,
                                        const char *const *fields,
                                        struct pf_error *err);

/* Reads path as delimited text with delimiter delim (',', ';' or '\t'),
 * calling row() for each row. Lines starting with '#' are skipped when
 * skip_hash is 1. Returns PF_ERR_IO (cannot open or read), PF_ERR_PARSE
 * (malformed quoting, with the line), PF_ERR_NOMEM, or what row() returned. */
enum pf_status pf_csv_read(const char *path, char delim, int skip_hash,
                           pf_csv_row_fn row, void *user, struct pf_error *err);

/* The same for text written without any quoting (SphygmoCor CvMS exports):
 * a '"' is an ordinary character wherever it stands. */
enum pf_status pf_csv_read_unquoted(const char *path, char delim, pf_csv_row_fn row,
                                    void *user, struct pf_error *err);

/* Guesses the delimiter of path from its first lines that are not blank or
 * '#' comments: the one of tab, ';' and ',' (in that order of preference on
 * ties) that occurs, outside quotes, the same non-zero number of times on
 * each. When none occurs (one column) *delim = ','. PF_ERR_IO when the file
 * cannot be opened. */
enum pf_status pf_csv_detect_delim(const char *path, char *delim,
                                   struct pf_error *err);

#endif
