/* Private helpers of the studies layer (src/study). */
#ifndef HSCARA_STUDY_INTERNAL_H
#define HSCARA_STUDY_INTERNAL_H

#include <stddef.h>

/* An SQL identifier: "name" with embedded quotes doubled. */
void hs_sql_quoted(const char *name, char *buf, size_t n);

#include "hscara/common.h"
/* DB_PATH.records/, created if needed, for --keep-records; its path into buf. */
int hs_records_dir(const char *db_path, char *buf, size_t n, hs_error *err);

#endif
