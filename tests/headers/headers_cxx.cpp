// Compile check: every public header, through hscara.h, is valid C++17 (-pedantic) with
// C linkage, so C++ programs can include and link hscara.
#include "hscara/hscara.h"

#include <type_traits>

// A C++ translation unit sees the C declarations with C linkage: these function pointer
// types must match the declarations exactly.
static_assert(std::is_same<decltype(&hs_model_create),
                           int (*)(const hs_plant_params *, hs_model **, hs_error *)>::value,
              "hs_model_create as declared for C");
static_assert(std::is_standard_layout<hs_plant_params>::value, "plain C struct");

int hs_headers_cxx_check();
int hs_headers_cxx_check() { return hs_version() != nullptr && HS_OK == 0; }
