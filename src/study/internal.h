/* Private helpers of the studies layer (src/study). */
#ifndef HSCARA_STUDY_INTERNAL_H
#define HSCARA_STUDY_INTERNAL_H

#include <stddef.h>

/* An SQL identifier: "name" with embedded quotes doubled. */
void hs_sql_quoted(const char *name, char *buf, size_t n);

#endif
