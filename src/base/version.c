/* version.c: the library's version (include/pulsefit/version.h). */
#include "pulsefit/version.h"

const char *pf_version(void) { return PF_VERSION_STRING; }

int pf_version_number(void) { return PF_VERSION_NUMBER; }
