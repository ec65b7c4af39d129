/* libmatio loaded on first use (matio_lazy.h). */
#include "matio_lazy.h"

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>

#ifndef HS_MATIO_SONAME
#define HS_MATIO_SONAME "libmatio.so"
#endif

const hs_matio *hs_matio_api = NULL;

static hs_matio api;
static pthread_once_t once = PTHREAD_ONCE_INIT;
static char why[512];

/* dlsym into a function pointer of the right type (POSIX: a void * holding a function
 * address converts back; memcpy keeps the conversion defined in ISO C) */
#define SYM(field, name)                                                                      \
  do {                                                                                        \
    void *p_ = dlsym(h, name);                                                                \
    if (!p_) {                                                                                \
      snprintf(why, sizeof why, "%s has no %s", HS_MATIO_SONAME, name);                       \
      return;                                                                                 \
    }                                                                                         \
    memcpy(&api.field, &p_, sizeof p_);                                                       \
  } while (0)

static void load(void) {
  void *h = dlopen(HS_MATIO_SONAME, RTLD_NOW | RTLD_LOCAL);
  if (!h) {
    const char *e = dlerror();
    snprintf(why, sizeof why, "%s", e ? e : HS_MATIO_SONAME ": cannot be loaded");
    return;
  }
  SYM(CreateVer, "Mat_CreateVer");
  SYM(Open, "Mat_Open");
  SYM(Close, "Mat_Close");
  SYM(VarCreate, "Mat_VarCreate");
  SYM(VarCreateStruct, "Mat_VarCreateStruct");
  SYM(VarFree, "Mat_VarFree");
  SYM(VarGetStructFieldByName, "Mat_VarGetStructFieldByName");
  SYM(VarGetNumberOfFields, "Mat_VarGetNumberOfFields");
  SYM(VarGetStructFieldnames, "Mat_VarGetStructFieldnames");
  SYM(VarRead, "Mat_VarRead");
  SYM(VarReadNextInfo, "Mat_VarReadNextInfo");
  SYM(VarSetCell, "Mat_VarSetCell");
  SYM(VarSetStructFieldByName, "Mat_VarSetStructFieldByName");
  SYM(VarWrite, "Mat_VarWrite");
  hs_matio_api = &api; /* the library stays loaded for the life of the process */
}

const hs_matio *hs_matio_load(hs_error *err) {
  pthread_once(&once, load);
  if (!hs_matio_api)
    hs_error_set(err, HS_EIO, "MAT files need libmatio (Debian libmatio11): %s", why);
  return hs_matio_api;
}
