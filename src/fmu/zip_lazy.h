/* libzip, loaded on first use (zip_lazy.c): linked, it made every hscara process load
 * libzip and libcrypto (3,400 of the 4,600 symbol bindings left at `hscara list`'s start),
 * though only `hscara fmu` packs an archive. pack() calls hs_zip_load() first; the zip_*
 * names below then go through the loaded library, with libzip's own prototypes.
 * Include this instead of <zip.h>. */
#ifndef HSCARA_FMU_ZIP_LAZY_H
#define HSCARA_FMU_ZIP_LAZY_H

#include <zip.h>

#include "hscara/common.h"

#define HS_ZIP_FUNCS(X)                                                                       \
  X(close) X(discard) X(error_fini) X(error_init) X(error_strerror) X(file_add)               \
  X(file_set_external_attributes) X(open_from_source) X(source_buffer)                        \
  X(source_buffer_create) X(source_close) X(source_free) X(source_keep) X(source_open)        \
  X(source_read) X(source_stat) X(stat_init) X(strerror)

#define HS_ZIP_FIELD(n) __typeof__(zip_##n) *n;
typedef struct hs_zip {
  HS_ZIP_FUNCS(HS_ZIP_FIELD)
} hs_zip;
#undef HS_ZIP_FIELD

/* The loaded library (once, thread-safe), or NULL with err saying why. */
const hs_zip *hs_zip_load(hs_error *err);
/* set by a successful hs_zip_load; read only after one */
extern const hs_zip *hs_zip_api;

#define zip_close (*hs_zip_api->close)
#define zip_discard (*hs_zip_api->discard)
#define zip_error_fini (*hs_zip_api->error_fini)
#define zip_error_init (*hs_zip_api->error_init)
#define zip_error_strerror (*hs_zip_api->error_strerror)
#define zip_file_add (*hs_zip_api->file_add)
#define zip_file_set_external_attributes (*hs_zip_api->file_set_external_attributes)
#define zip_open_from_source (*hs_zip_api->open_from_source)
#define zip_source_buffer (*hs_zip_api->source_buffer)
#define zip_source_buffer_create (*hs_zip_api->source_buffer_create)
#define zip_source_close (*hs_zip_api->source_close)
#define zip_source_free (*hs_zip_api->source_free)
#define zip_source_keep (*hs_zip_api->source_keep)
#define zip_source_open (*hs_zip_api->source_open)
#define zip_source_read (*hs_zip_api->source_read)
#define zip_source_stat (*hs_zip_api->source_stat)
#define zip_stat_init (*hs_zip_api->stat_init)
#define zip_strerror (*hs_zip_api->strerror)

#endif
