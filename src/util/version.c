/* The linked library's version (hscara/version.h). */
#include "hscara/version.h"

const char *hs_version(void) { return HS_VERSION_STRING; }
