/* SQLite loaded on first use (sqlite_lazy.h). */
#include "sqlite_lazy.h"

#include <stdio.h>
#include <string.h>

#include "../sim/lazy_lib.h"

#ifndef HS_SQLITE_SONAME
#define HS_SQLITE_SONAME "libsqlite3.so"
#endif

const hs_sqlite *hs_sqlite_api = NULL;

#define HS_SQLITE_NAME(n) "sqlite3_" #n,
static const char *const names[] = {HS_SQLITE_FUNCS(HS_SQLITE_NAME)
                                        HS_SQLITE_SAFE(HS_SQLITE_NAME) NULL};
#undef HS_SQLITE_NAME
static void *slots[sizeof names / sizeof names[0]];
static hs_lazy_lib lib = {HS_SQLITE_SONAME, names, slots, PTHREAD_ONCE_INIT, 0, {0}};
static hs_sqlite api;
static pthread_once_t once = PTHREAD_ONCE_INIT;
static char why[600];

/* the addresses into typed pointers (memcpy: see plplot_lazy.c) */
static void fill(void) {
  size_t k = 0;
#define HS_SQLITE_COPY(n) memcpy(&api.n, &slots[k++], sizeof(void *));
  HS_SQLITE_FUNCS(HS_SQLITE_COPY)
  HS_SQLITE_SAFE(HS_SQLITE_COPY)
#undef HS_SQLITE_COPY
  hs_sqlite_api = &api;
}

static const hs_sqlite *load(void) {
  if (hs_sqlite_api) return hs_sqlite_api;
  if (!hs_lazy_lib_load(&lib)) {
    snprintf(why, sizeof why, "results databases need SQLite (Debian libsqlite3-0): %s",
             lib.why);
    return NULL;
  }
  pthread_once(&once, fill);
  return hs_sqlite_api;
}

int hs_sqlite_open_v2(const char *path, sqlite3 **db, int flags, const char *vfs) {
  *db = NULL;
  const hs_sqlite *a = load();
  return a ? a->open_v2(path, db, flags, vfs) : SQLITE_CANTOPEN;
}

int hs_sqlite_close(sqlite3 *db) { return hs_sqlite_api ? hs_sqlite_api->close(db) : SQLITE_OK; }

const char *hs_sqlite_errmsg(sqlite3 *db) {
  return hs_sqlite_api ? hs_sqlite_api->errmsg(db) : why;
}

const char *hs_sqlite_errstr(int rc) { return hs_sqlite_api ? hs_sqlite_api->errstr(rc) : why; }

int hs_sqlite_extended_errcode(sqlite3 *db) {
  return hs_sqlite_api ? hs_sqlite_api->extended_errcode(db) : SQLITE_CANTOPEN;
}

int hs_sqlite_finalize(sqlite3_stmt *st) {
  return hs_sqlite_api ? hs_sqlite_api->finalize(st) : SQLITE_OK;
}

int hs_sqlite_system_errno(sqlite3 *db) {
  return hs_sqlite_api ? hs_sqlite_api->system_errno(db) : 0;
}
