/* man.c: writes pulsefit(1) in roff (man(7) macros) from cli_commands:
 * each command's synopsis, description and option table, the same text
 * `pulsefit COMMAND --help` prints. Run as the hidden `pulsefit --man`;
 * `make install` stores its output as pulsefit.1. */
#include <string.h>

#include "cli.h"
#include "man.h"

/* Writes text with roff escapes: backslash as \e, '-' as \-, and a
 * zero-width \& before a line that starts with '.' or '\''. */
static void roff_text(FILE *f, const char *text) {
  int line_start = 1;
  for (const char *s = text; *s != '\0'; s++) {
    if (line_start && (*s == '.' || *s == '\'')) fputs("\\&", f);
    if (*s == '\\')
      fputs("\\e", f);
    else if (*s == '-')
      fputs("\\-", f);
    else
      fputc(*s, f);
    line_start = *s == '\n';
  }
}

/* One option as a tagged paragraph: "\-o, \-\-output FILE" then its help. */
static void man_option(FILE *f, const struct cli_opt *o) {
  fputs(".TP\n", f);
  if (o->short_name) fprintf(f, "\\fB\\-%c\\fR, ", o->short_name);
  fputs("\\fB\\-\\-", f);
  roff_text(f, o->name);
  fputs("\\fR", f);
  if (o->arg != NULL) {
    fputs(" \\fI", f);
    roff_text(f, o->arg);
    fputs("\\fR", f);
  }
  fputc('\n', f);
  roff_text(f, o->help);
  fputc('\n', f);
}

/* One command: a subsection with synopsis, description and options. */
static void man_command(FILE *f, const struct cli_command *c) {
  fprintf(f, ".SS \"pulsefit %s\"\n", c->name);
  roff_text(f, c->summary);
  fputs(".\n.PP\n.B pulsefit ", f);
  roff_text(f, c->name);
  fputs("\n", f);
  roff_text(f, c->usage);
  fputs("\n.PP\n", f);
  roff_text(f, c->description);
  fputs("\n.PP\nOptions:\n", f);
  for (const struct cli_opt *o = c->opts; o->name != NULL; o++) man_option(f, o);
  fputs(".TP\n\\fB\\-h\\fR, \\fB\\-\\-help\\fR\nshow this help and exit\n"
        ".TP\n\\fB\\-\\-version\\fR\nshow the version and exit\n", f);
}

void cli_print_man(FILE *f) {
  fprintf(f, ".TH PULSEFIT 1 \"\" \"pulsefit %s\" \"User Commands\"\n", PF_VERSION);
  fputs(".SH NAME\npulsefit \\- fit the quasi\\-lumped arterial pulse model to "
        "pressure recordings\n.SH SYNOPSIS\n.B pulsefit\n\\fICOMMAND\\fR "
        "[\\fIOPTIONS\\fR] ...\n.br\n.B pulsefit\n\\-\\-help | \\-\\-version\n"
        ".SH DESCRIPTION\n",
        f);
  fputs("pulsefit evaluates and fits the quasi-lumped model of the arterial pulse.\n"
        "Each command has its own options, listed below; "
        "\\fBpulsefit\\fR \\fICOMMAND\\fR \\fB\\-\\-help\\fR prints the same text.\n"
        ".SH COMMANDS\n",
        f);
  for (int i = 0; cli_commands[i] != NULL; i++) man_command(f, cli_commands[i]);
  fputs(".SH EXIT STATUS\n.TP\n0\nsuccess\n.TP\n1\nruntime failure (output not "
        "writable, out of memory)\n.TP\n2\nbad command line\n.TP\n3\ninvalid input "
        "file or parameter\n.TP\n4\nnot converged, or some batch files failed\n.TP\n"
        "130\ninterrupted (SIGINT or SIGTERM)\n",
        f);
}
