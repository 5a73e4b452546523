/* jsonread.h: reading JSON documents back (pulsefit's own reports and
 * summaries, for `pulsefit index` and `pulsefit merge`), over cJSON
 * (json_cjson.c, the only file that includes <cJSON.h>). A parsed document
 * is a struct pf_json (output.h); its members are borrowed views into it. */
#ifndef PULSEFIT_JSONREAD_H
#define PULSEFIT_JSONREAD_H

#include <stddef.h>

#include "io/output.h"
#include "pulsefit/status.h"

/* Reads and parses the file at path into *out (free it with pf_json_free).
 * PF_ERR_IO when it cannot be read, PF_ERR_PARSE when it is not one JSON
 * value (err names the file and the line of the error), PF_ERR_NOMEM. */
enum pf_status pf_json_read_file(const char *path, struct pf_json **out,
                                 struct pf_error *err);

/* The member key of object j (case-sensitive), or NULL when j is not an
 * object or has no such member. j may be NULL. */
const struct pf_json *pf_json_get(const struct pf_json *j, const char *key);

/* The number of elements of array j (0 when j is NULL or not an array). */
size_t pf_json_count(const struct pf_json *j);

/* Element i of array j, or NULL. */
const struct pf_json *pf_json_at(const struct pf_json *j, size_t i);

/* The text of string j, or NULL when j is not a string. */
const char *pf_json_text(const struct pf_json *j);

/* The value of number j; NaN when j is NULL, null or not a number. */
double pf_json_number(const struct pf_json *j);

/* 1 for true, 0 for false, -1 when j is not a boolean. */
int pf_json_truth(const struct pf_json *j);

#endif
