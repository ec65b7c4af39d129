/* PLplot, loaded on first use (plplot_lazy.c): linking it made every hscara process load
 * libplplot and its ten dependencies at start. A figure's code calls hs_plplot_load()
 * first; the pl* names below then go through the loaded library's functions, with
 * PLplot's own prototypes (plplot.h). Include this instead of <plplot.h>. */
#ifndef HSCARA_IO_PLPLOT_LAZY_H
#define HSCARA_IO_PLPLOT_LAZY_H

#include <plplot.h>

#include "hscara/common.h"

/* every PLplot function hscara calls (its c_ name) */
#define HS_PLPLOT_FUNCS(X)                                                                    \
  X(pladv) X(plbox) X(plcol0) X(plcol1) X(plend) X(plfill) X(plinit) X(pllab) X(pllegend)     \
  X(plline) X(pllsty) X(plmtex) X(plpoin) X(plschr) X(plscmap1n) X(plscol0) X(plscolbg)       \
  X(plsdev) X(plsfnam) X(plspage) X(plssub) X(plvasp) X(plvpor) X(plwidth) X(plwind)

#define HS_PLPLOT_FIELD(n) __typeof__(c_##n) *n##_;
typedef struct hs_plplot {
  HS_PLPLOT_FUNCS(HS_PLPLOT_FIELD)
} hs_plplot;
#undef HS_PLPLOT_FIELD

/* The loaded library (once, thread-safe), or NULL with err saying why. */
const hs_plplot *hs_plplot_load(hs_error *err);
/* set by a successful hs_plplot_load; read only after one */
extern const hs_plplot *hs_plplot_api;

#undef pladv
#undef plbox
#undef plcol0
#undef plcol1
#undef plend
#undef plfill
#undef plinit
#undef pllab
#undef pllegend
#undef plline
#undef pllsty
#undef plmtex
#undef plpoin
#undef plschr
#undef plscmap1n
#undef plscol0
#undef plscolbg
#undef plsdev
#undef plsfnam
#undef plspage
#undef plssub
#undef plvasp
#undef plvpor
#undef plwidth
#undef plwind
#define pladv (*hs_plplot_api->pladv_)
#define plbox (*hs_plplot_api->plbox_)
#define plcol0 (*hs_plplot_api->plcol0_)
#define plcol1 (*hs_plplot_api->plcol1_)
#define plend (*hs_plplot_api->plend_)
#define plfill (*hs_plplot_api->plfill_)
#define plinit (*hs_plplot_api->plinit_)
#define pllab (*hs_plplot_api->pllab_)
#define pllegend (*hs_plplot_api->pllegend_)
#define plline (*hs_plplot_api->plline_)
#define pllsty (*hs_plplot_api->pllsty_)
#define plmtex (*hs_plplot_api->plmtex_)
#define plpoin (*hs_plplot_api->plpoin_)
#define plschr (*hs_plplot_api->plschr_)
#define plscmap1n (*hs_plplot_api->plscmap1n_)
#define plscol0 (*hs_plplot_api->plscol0_)
#define plscolbg (*hs_plplot_api->plscolbg_)
#define plsdev (*hs_plplot_api->plsdev_)
#define plsfnam (*hs_plplot_api->plsfnam_)
#define plspage (*hs_plplot_api->plspage_)
#define plssub (*hs_plplot_api->plssub_)
#define plvasp (*hs_plplot_api->plvasp_)
#define plvpor (*hs_plplot_api->plvpor_)
#define plwidth (*hs_plplot_api->plwidth_)
#define plwind (*hs_plplot_api->plwind_)

#endif
