/* sha256_nettle.c: the nettle adapter: SHA-256 of files and buffers. */
#include <stdio.h>

#include <nettle/sha2.h>

#include "io/hash.h"

static void to_hex(const unsigned char *d, char hex[PF_SHA256_HEX]) {
  static const char digits[] = "0123456789abcdef";
  for (int i = 0; i < SHA256_DIGEST_SIZE; i++) {
    hex[2 * i] = digits[d[i] >> 4];
    hex[2 * i + 1] = digits[d[i] & 15];
  }
  hex[2 * SHA256_DIGEST_SIZE] = '\0';
}

enum pf_status pf_sha256_file(const char *path, char hex[PF_SHA256_HEX],
                              struct pf_error *err) {
  FILE *f = fopen(path, "rb");
  if (f == NULL) return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open file");
  struct sha256_ctx ctx;
  sha256_init(&ctx);
  unsigned char buf[65536];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) sha256_update(&ctx, n, buf);
  int bad = ferror(f);
  fclose(f);
  if (bad) return pf_error_set(err, PF_ERR_IO, path, 0, "cannot read file");
  unsigned char d[SHA256_DIGEST_SIZE];
  sha256_digest(&ctx, SHA256_DIGEST_SIZE, d);
  to_hex(d, hex);
  return PF_OK;
}

void pf_sha256_buffer(const void *data, size_t n, char hex[PF_SHA256_HEX]) {
  struct sha256_ctx ctx;
  unsigned char d[SHA256_DIGEST_SIZE];
  sha256_init(&ctx);
  sha256_update(&ctx, n, data);
  sha256_digest(&ctx, SHA256_DIGEST_SIZE, d);
  to_hex(d, hex);
}
