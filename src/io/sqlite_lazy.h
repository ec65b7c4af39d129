/* SQLite, loaded on first use (sqlite_lazy.c): linking it made every hscara process load
 * it at start, also those that never open a results database. Include this instead of
 * <sqlite3.h>: the sqlite3_* names below then go through the loaded library's functions,
 * with SQLite's own prototypes. sqlite3_open_v2 loads the library; when it cannot be
 * loaded, it fails with SQLITE_CANTOPEN and a NULL handle, and sqlite3_errmsg(NULL) /
 * sqlite3_errstr say why; closing and finalising NULL are no-ops as in SQLite. The other
 * functions that need a handle are only reached with one
 * from a successful open, so the library is loaded by then. */
#ifndef HSCARA_IO_SQLITE_LAZY_H
#define HSCARA_IO_SQLITE_LAZY_H

#include <sqlite3.h>

/* the functions that take an open handle or statement */
#define HS_SQLITE_FUNCS(X)                                                                    \
  X(bind_double) X(bind_int) X(bind_int64) X(bind_null) X(bind_text) X(busy_timeout)          \
  X(clear_bindings) X(column_double) X(column_int) X(column_int64) X(column_text)             \
  X(column_type) X(db_config) X(db_readonly) X(errcode) X(exec) X(free) X(prepare_v2)         \
  X(reset) X(step)
/* and those that may be called without one (safe before and without the library) */
#define HS_SQLITE_SAFE(X)                                                                     \
  X(open_v2) X(close) X(errmsg) X(errstr) X(extended_errcode) X(finalize) X(system_errno)

#define HS_SQLITE_FIELD(n) __typeof__(sqlite3_##n) *n;
typedef struct hs_sqlite {
  HS_SQLITE_FUNCS(HS_SQLITE_FIELD)
  HS_SQLITE_SAFE(HS_SQLITE_FIELD)
} hs_sqlite;
#undef HS_SQLITE_FIELD

/* set once sqlite3_open_v2 has loaded the library */
extern const hs_sqlite *hs_sqlite_api;

int hs_sqlite_open_v2(const char *path, sqlite3 **db, int flags, const char *vfs);
int hs_sqlite_close(sqlite3 *db);
const char *hs_sqlite_errmsg(sqlite3 *db);
const char *hs_sqlite_errstr(int rc);
int hs_sqlite_extended_errcode(sqlite3 *db);
int hs_sqlite_finalize(sqlite3_stmt *st);
int hs_sqlite_system_errno(sqlite3 *db);

#define sqlite3_open_v2 hs_sqlite_open_v2
#define sqlite3_close hs_sqlite_close
#define sqlite3_errmsg hs_sqlite_errmsg
#define sqlite3_errstr hs_sqlite_errstr
#define sqlite3_extended_errcode hs_sqlite_extended_errcode
#define sqlite3_finalize hs_sqlite_finalize
#define sqlite3_system_errno hs_sqlite_system_errno
#define sqlite3_bind_double (*hs_sqlite_api->bind_double)
#define sqlite3_bind_int (*hs_sqlite_api->bind_int)
#define sqlite3_bind_int64 (*hs_sqlite_api->bind_int64)
#define sqlite3_bind_null (*hs_sqlite_api->bind_null)
#define sqlite3_bind_text (*hs_sqlite_api->bind_text)
#define sqlite3_busy_timeout (*hs_sqlite_api->busy_timeout)
#define sqlite3_clear_bindings (*hs_sqlite_api->clear_bindings)
#define sqlite3_column_double (*hs_sqlite_api->column_double)
#define sqlite3_column_int (*hs_sqlite_api->column_int)
#define sqlite3_column_int64 (*hs_sqlite_api->column_int64)
#define sqlite3_column_text (*hs_sqlite_api->column_text)
#define sqlite3_column_type (*hs_sqlite_api->column_type)
#define sqlite3_db_config (*hs_sqlite_api->db_config)
#define sqlite3_db_readonly (*hs_sqlite_api->db_readonly)
#define sqlite3_errcode (*hs_sqlite_api->errcode)
#define sqlite3_exec (*hs_sqlite_api->exec)
#define sqlite3_free (*hs_sqlite_api->free)
#define sqlite3_prepare_v2 (*hs_sqlite_api->prepare_v2)
#define sqlite3_reset (*hs_sqlite_api->reset)
#define sqlite3_step (*hs_sqlite_api->step)

#endif
