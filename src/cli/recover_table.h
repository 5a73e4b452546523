/* recover_table.h: `pulsefit recover --random` (recover_table.c). */
#ifndef PULSEFIT_CLI_RECOVER_TABLE_H
#define PULSEFIT_CLI_RECOVER_TABLE_H

#include "pulsefit/recover.h"

/* Runs n cases of class o and prints the class and parameter tables (with
 * show_cases, one line per case first). Returns an exit code. */
int recover_random_main(const struct pf_recover_random_opts *o, int n, int show_cases);

#endif
