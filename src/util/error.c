#include "hscara/common.h"

#include <stdarg.h>
#include <stdio.h>

int hs_error_set(hs_error *err, int code, const char *fmt, ...) {
  if (err) {
    va_list ap;
    va_start(ap, fmt);
    err->code = code;
    vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
  }
  return code;
}

const char *hs_status_name(int code) {
  switch (code) {
  case HS_OK: return "ok";
  case HS_EINVAL: return "invalid argument";
  case HS_ENOMEM: return "out of memory";
  case HS_EUNREACHABLE: return "unreachable point";
  case HS_EDIVERGED: return "simulation diverged";
  case HS_EIO: return "i/o error";
  case HS_EPARSE: return "parse error";
  case HS_ESOLVER: return "solver failure";
  default: return "unknown error";
  }
}
