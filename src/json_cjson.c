/* json_cjson.c: the cJSON adapter behind struct pf_json. The only file that
 * includes <cJSON.h>. Non-finite numbers never reach the output: they are
 * written as null. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cJSON.h>

#include "pulsefit/output.h"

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
