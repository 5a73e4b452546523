/* main.c: the pulsefit command line: dispatches to a subcommand, prints the
 * top-level --help and --version. Each command lives in cmd_NAME.c. */
#include <stdio.h>
#include <string.h>


#include "cli.h"
#include "man.h"

extern const struct cli_command cmd_model, cmd_derive, cmd_inspect, cmd_profile, cmd_fit,
    cmd_synth, cmd_recover, cmd_batch, cmd_index, cmd_merge;

const struct cli_command *const cli_commands[] = {&cmd_model, &cmd_derive, &cmd_inspect,
                                                   &cmd_profile, &cmd_fit, &cmd_synth, &cmd_recover, &cmd_batch, &cmd_index, &cmd_merge, NULL};

static void print_help(FILE *f) {
  fprintf(f,
          "Usage: pulsefit COMMAND [OPTIONS] ...\n\n"
          "Fits the quasi-lumped model of the arterial pulse to pressure recordings.\n\n"
          "Commands:\n");
  for (int i = 0; cli_commands[i] != NULL; i++)
    fprintf(f, "  %-10s %s\n", cli_commands[i]->name, cli_commands[i]->summary);
  fprintf(f,
          "\nOptions:\n  -h, --help     show this help and exit\n"
          "  -V, --version  show the version and exit\n\n"
          "Run 'pulsefit COMMAND --help' for a command's options.\n"
          "Exit codes: 0 ok, 1 runtime failure, 2 usage, 3 invalid input, "
          "4 not converged.\n");
}

int main(int argc, char **argv) {
  pf_init(); /* GSL's aborting error handler off: the library checks every status */
  if (argc < 2) {
    print_help(stderr);
    return CLI_EXIT_USAGE;
  }
  const char *name = argv[1];
  if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0) {
    print_help(stdout);
    return CLI_EXIT_OK;
  }
  if (strcmp(name, "--man") == 0) { /* hidden: the man page, for make install */
    cli_print_man(stdout);
    return CLI_EXIT_OK;
  }
  if (strcmp(name, "--check-options") == 0) /* hidden: the option tables, for the tests */
    return cli_check_commands(stderr) == 0 ? CLI_EXIT_OK : CLI_EXIT_RUNTIME;
  if (strcmp(name, "--version") == 0 || strcmp(name, "-V") == 0) {
    if (argc > 2) return cli_usage_error(NULL, "%s takes no other argument, got '%s'", name, argv[2]);
    printf("pulsefit %s\n", PF_VERSION);
    return CLI_EXIT_OK;
  }
  for (int i = 0; cli_commands[i] != NULL; i++)
    if (strcmp(cli_commands[i]->name, name) == 0)
      return cli_commands[i]->run(argc - 1, argv + 1);
  return cli_usage_error(NULL, "unknown command '%s'", name);
}
