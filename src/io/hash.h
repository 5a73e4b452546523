/* hash.h: SHA-256 of files and buffers, as lowercase hex (for reports and
 * batch --resume). Implemented over nettle in sha256_nettle.c. */
#ifndef PULSEFIT_HASH_H
#define PULSEFIT_HASH_H

#include <stddef.h>

#include "pulsefit/status.h"

#define PF_SHA256_HEX 65 /* 64 hex digits and the NUL */

/* SHA-256 of the file at path. PF_ERR_IO when it cannot be read. */
enum pf_status pf_sha256_file(const char *path, char hex[PF_SHA256_HEX],
                              struct pf_error *err);

/* SHA-256 of n bytes at data. */
void pf_sha256_buffer(const void *data, size_t n, char hex[PF_SHA256_HEX]);

#endif
