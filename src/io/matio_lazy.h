/* libmatio, loaded on first use (matio_lazy.c). Linking it pulls in HDF5 and its
 * dependencies (38 shared libraries), which every hscara process would load at start
 * whether it writes a MAT file or not: about 14 ms per process on the reference machine,
 * half of `hscara list`. The MAT writers and the reader call hs_matio_load() first; the
 * Mat_* names below then go through the loaded library's functions, with matio's own
 * prototypes (matio.h). Include this instead of <matio.h>. */
#ifndef HSCARA_IO_MATIO_LAZY_H
#define HSCARA_IO_MATIO_LAZY_H

#include <matio.h>

#include "hscara/common.h"

typedef struct hs_matio {
  __typeof__(Mat_CreateVer) *CreateVer;
  __typeof__(Mat_Open) *Open;
  __typeof__(Mat_Close) *Close;
  __typeof__(Mat_VarCreate) *VarCreate;
  __typeof__(Mat_VarCreateStruct) *VarCreateStruct;
  __typeof__(Mat_VarFree) *VarFree;
  __typeof__(Mat_VarGetStructFieldByName) *VarGetStructFieldByName;
  __typeof__(Mat_VarGetNumberOfFields) *VarGetNumberOfFields;
  __typeof__(Mat_VarGetStructFieldnames) *VarGetStructFieldnames;
  __typeof__(Mat_VarRead) *VarRead;
  __typeof__(Mat_VarReadNextInfo) *VarReadNextInfo;
  __typeof__(Mat_VarSetCell) *VarSetCell;
  __typeof__(Mat_VarSetStructFieldByName) *VarSetStructFieldByName;
  __typeof__(Mat_VarWrite) *VarWrite;
} hs_matio;

/* The loaded library (loaded once, thread-safe), or NULL with err saying why ("MAT files
 * need libmatio: ..."). */
const hs_matio *hs_matio_load(hs_error *err);

/* set by a successful hs_matio_load; read only after one */
extern const hs_matio *hs_matio_api;

#define Mat_CreateVer(...) hs_matio_api->CreateVer(__VA_ARGS__)
#define Mat_Open(...) hs_matio_api->Open(__VA_ARGS__)
#define Mat_Close(...) hs_matio_api->Close(__VA_ARGS__)
#define Mat_VarCreate(...) hs_matio_api->VarCreate(__VA_ARGS__)
#define Mat_VarCreateStruct(...) hs_matio_api->VarCreateStruct(__VA_ARGS__)
#define Mat_VarFree(...) hs_matio_api->VarFree(__VA_ARGS__)
#define Mat_VarGetStructFieldByName(...) hs_matio_api->VarGetStructFieldByName(__VA_ARGS__)
#define Mat_VarGetNumberOfFields(...) hs_matio_api->VarGetNumberOfFields(__VA_ARGS__)
#define Mat_VarGetStructFieldnames(...) hs_matio_api->VarGetStructFieldnames(__VA_ARGS__)
#define Mat_VarRead(...) hs_matio_api->VarRead(__VA_ARGS__)
#define Mat_VarReadNextInfo(...) hs_matio_api->VarReadNextInfo(__VA_ARGS__)
#define Mat_VarSetCell(...) hs_matio_api->VarSetCell(__VA_ARGS__)
#define Mat_VarSetStructFieldByName(...) hs_matio_api->VarSetStructFieldByName(__VA_ARGS__)
#define Mat_VarWrite(...) hs_matio_api->VarWrite(__VA_ARGS__)

#endif
