/* cmd_merge.c: `pulsefit merge OUT1 OUT2 ... -o OUT`: joins the outputs of
 * `pulsefit batch --shard K/N` runs (or of any batch runs over disjoint
 * inputs): checks that they were made with the same parameter files and
 * settings and that no id is in two of them, copies (or moves) the per-id
 * directories into OUT and writes OUT/summary.csv and summary.json as one
 * unsharded run would have. docs/cli.md, docs/scaling.md. */
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "io/output.h"
#include "pulsefit/batch.h"

enum merge_opt { MG_OUTPUT = 1, MG_MOVE, MG_PARTIAL, MG_QUIET };

static const struct cli_opt merge_opts[] = {
    {MG_OUTPUT, "output", 'o', "DIR", "output folder of the merge (created, with its parents, if missing); required"},
    {MG_MOVE, "move", 0, NULL, "move the per-id directories instead of copying (consumes the inputs)"},
    {MG_PARTIAL, "partial", 0, NULL, "merge even when some shards of K/N are missing"},
    {MG_QUIET, "quiet", 'q', NULL, "print nothing but errors"},
    CLI_OPT_END};

static int run_merge(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_merge = {
    "merge", "join the outputs of sharded batch runs into one",
    "OUT1 OUT2 ... -o OUT [--move] [--partial]",
    "Joins batch output directories (normally the N shards of 'pulsefit batch\n"
    "--shard K/N'): refuses outputs of different parameter files or settings,\n"
    "an id found twice and, without --partial, a missing shard. Copies each\n"
    "OUTk/ID/ to OUT/ID/ (--move renames them) and writes OUT/summary.csv and\n"
    "summary.json, equal to those of one unsharded run apart from time_s\n"
    "(the summary-export columns come from the shards' rows; shards that read\n"
    "other summary exports are refused). Exit status 0 when every input is ok,\n"
    "4 when some failed, a shard was interrupted or a summary export could not\n"
    "be read.",
    merge_opts, handle, run_merge};

/* Options. */
struct merge_args {
  const char *out;          /* -o */
  int move, partial, quiet; /* flags */
};

static int handle(void *user, int id, const char *arg) {
  struct merge_args *a = user;
  switch ((enum merge_opt)id) {
    case MG_OUTPUT: a->out = arg; return 0;
    case MG_MOVE: a->move = 1; return 0;
    case MG_PARTIAL: a->partial = 1; return 0;
    case MG_QUIET: a->quiet = 1; return 0;
  }
  return CLI_OPT_UNHANDLED;
}

/* Merges and reports. Returns an exit code. */
static int merge(const struct merge_args *a, char **dirs, int m) {
  struct pf_error err = {0};
  struct pf_batch_merge_options o = {a->move, a->partial, PF_VERSION};
  struct pf_batch_merge_result r;
  enum pf_status st = pf_batch_merge((const char *const *)dirs, m, a->out, &o, &r, &err);
  if (st != PF_OK) {
    int rc = cli_fail(st, &err);
    return r.writing ? CLI_EXIT_RUNTIME : rc;
  }
  if (!a->quiet)
    printf("merge: %d outputs, %zu inputs, %zu failed%s; wrote %s/summary.csv\n", m, r.n_inputs,
           r.n_failed, r.interrupted ? ", some interrupted" : "", a->out);
  return r.n_failed || r.interrupted || r.summary_failed ? CLI_EXIT_NOCONV : CLI_EXIT_OK;
}

static int run_merge(int argc, char **argv) {
  struct merge_args a = {0};
  int first, rc = cli_parse(&cmd_merge, argc, argv, &a, &first);
  if (rc >= 0) return rc;
  if (a.out == NULL) return cli_usage_error(&cmd_merge, "-o OUT is required");
  if (argc - first < 1) return cli_usage_error(&cmd_merge, "expected one or more batch outputs");
  if (strcmp(a.out, "-") == 0)
    return cli_usage_error(&cmd_merge, "-o takes a folder (the merged outputs and summary.csv); "
                           "'-' (stdout) cannot hold them");
  for (int i = first; i < argc; i++)
    if (strcmp(argv[i], "-") == 0)
      return cli_usage_error(&cmd_merge, "each input is a batch output folder; '-' (stdin) is not one");
  for (int i = first; i < argc; i++)
    if (pf_same_file(argv[i], a.out))
      return cli_usage_error(&cmd_merge, "-o %s is one of the inputs", a.out);
  return merge(&a, argv + first, argc - first);
}
