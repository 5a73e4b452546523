/* man.h: the pulsefit(1) manual page, generated from the same command and
 * option tables that --help prints (cli.h), for `pulsefit --man`. */
#ifndef PULSEFIT_CLI_MAN_H
#define PULSEFIT_CLI_MAN_H

#include <stdio.h>

/* Writes the man page of every command in cli_commands to f as roff. */
void cli_print_man(FILE *f);

#endif
