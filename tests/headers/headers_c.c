/* Compile check: the umbrella header alone is complete, strict C11 (built with -pedantic
 * and the project's warnings). */
#include "hscara/hscara.h"

int hs_headers_c_check(void);
int hs_headers_c_check(void) { return HS_VERSION_NUMBER > 0 && HS_OK == 0; }
