/* json_cjson.c: the cJSON adapter behind struct pf_json: building and
 * writing documents (output.h) and reading them back (jsonread.h). The only
 * file that includes <cJSON.h>. Non-finite numbers never reach the output:
 * they are written as null. */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cJSON.h>

#include "io/jsonread.h"
#include "io/output.h"

/* struct pf_json is a cJSON node in disguise. */
static cJSON *node(const struct pf_json *j) { return (cJSON *)(void *)j; }
static struct pf_json *wrap(cJSON *c) { return (struct pf_json *)(void *)c; }

struct pf_json *pf_json_object(void) { return wrap(cJSON_CreateObject()); }
struct pf_json *pf_json_array(void) { return wrap(cJSON_CreateArray()); }

/* Attaches item to j under key (object) or at the end (array). */
static enum pf_status attach(struct pf_json *j, const char *key, cJSON *item) {
  if (item == NULL) return PF_ERR_NOMEM;
  cJSON_bool ok = key != NULL ? cJSON_AddItemToObject(node(j), key, item)
                              : cJSON_AddItemToArray(node(j), item);
  if (!ok) {
    cJSON_Delete(item);
    return PF_ERR_NOMEM;
  }
  return PF_OK;
}

enum pf_status pf_json_add_number(struct pf_json *j, const char *key, double v) {
  return attach(j, key, isfinite(v) ? cJSON_CreateNumber(v) : cJSON_CreateNull());
}

enum pf_status pf_json_add_number_or_reason(struct pf_json *j, const char *key,
                                            double v, const char *reason) {
  enum pf_status st = pf_json_add_number(j, key, v);
  if (st != PF_OK || isfinite(v) || key == NULL) return st;
  char k[128];
  snprintf(k, sizeof k, "%s_reason", key);
  return pf_json_add_string(j, k, reason);
}

enum pf_status pf_json_add_string(struct pf_json *j, const char *key,
                                  const char *s) {
  return attach(j, key, cJSON_CreateString(s));
}

enum pf_status pf_json_add_bool(struct pf_json *j, const char *key, int b) {
  return attach(j, key, cJSON_CreateBool(b ? 1 : 0));
}

enum pf_status pf_json_add_null(struct pf_json *j, const char *key) {
  return attach(j, key, cJSON_CreateNull());
}

enum pf_status pf_json_add(struct pf_json *j, const char *key,
                           struct pf_json *child) {
  return attach(j, key, node(child));
}

enum pf_status pf_json_write(const struct pf_json *j, FILE *f) {
  char *text = cJSON_Print(node(j));
  if (text == NULL) return PF_ERR_NOMEM;
  int bad = fputs(text, f) == EOF || fputc('\n', f) == EOF;
  free(text);
  return bad ? PF_ERR_IO : PF_OK;
}

void pf_json_free(struct pf_json *j) { cJSON_Delete(node(j)); }

/* Reading (jsonread.h). */

/* The whole file at path, NUL-terminated, in *text (malloc'd). */
static enum pf_status slurp(const char *path, char **text, size_t *len, struct pf_error *err) {
  FILE *f = fopen(path, "rb");
  if (f == NULL) return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  size_t cap = 1 << 14, n = 0, got = 1;
  char *buf = malloc(cap);
  while (buf != NULL && got > 0) {
    if (n + 1 == cap) {
      char *nb = realloc(buf, 2 * cap);
      if (nb == NULL) {
        free(buf);
        fclose(f);
        return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
      }
      buf = nb;
      cap *= 2;
    }
    got = fread(&buf[n], 1, cap - n - 1, f);
    n += got;
  }
  int bad = ferror(f);
  fclose(f);
  if (buf == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  if (bad) {
    free(buf);
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot read");
  }
  buf[n] = '\0';
  *text = buf;
  *len = n;
  return PF_OK;
}

enum pf_status pf_json_read_file(const char *path, struct pf_json **out,
                                 struct pf_error *err) {
  char *text = NULL;
  size_t len = 0;
  *out = NULL;
  enum pf_status st = slurp(path, &text, &len, err);
  if (st != PF_OK) return st;
  const char *end = NULL;
  cJSON *doc = cJSON_ParseWithLengthOpts(text, len, &end, 0);
  size_t at = end && end >= text && end <= text + len ? (size_t)(end - text) : 0;
  for (; doc != NULL && at < len && strchr(" \t\r\n", text[at]) != NULL; at++) {}
  if (doc == NULL || at < len) {
    long line = 1;
    for (size_t i = 0; i < at && i < len; i++) line += text[i] == '\n';
    cJSON_Delete(doc);
    free(text);
    return pf_error_set(err, PF_ERR_PARSE, path, line, "not a JSON document");
  }
  free(text);
  *out = wrap(doc);
  return PF_OK;
}

const struct pf_json *pf_json_get(const struct pf_json *j, const char *key) {
  if (j == NULL || !cJSON_IsObject(node(j))) return NULL;
  return wrap(cJSON_GetObjectItemCaseSensitive(node(j), key));
}

size_t pf_json_count(const struct pf_json *j) {
  if (j == NULL || !cJSON_IsArray(node(j))) return 0;
  int n = cJSON_GetArraySize(node(j));
  return n > 0 ? (size_t)n : 0;
}

const struct pf_json *pf_json_at(const struct pf_json *j, size_t i) {
  if (i >= pf_json_count(j) || i > (size_t)INT_MAX) return NULL;
  return wrap(cJSON_GetArrayItem(node(j), (int)i));
}

const char *pf_json_text(const struct pf_json *j) {
  return j != NULL && cJSON_IsString(node(j)) ? node(j)->valuestring : NULL;
}

double pf_json_number(const struct pf_json *j) {
  return j != NULL && cJSON_IsNumber(node(j)) ? node(j)->valuedouble : NAN;
}

int pf_json_truth(const struct pf_json *j) {
  if (j == NULL || !cJSON_IsBool(node(j))) return -1;
  return cJSON_IsTrue(node(j)) ? 1 : 0;
}
