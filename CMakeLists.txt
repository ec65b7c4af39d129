cmake_minimum_required(VERSION 3.18)
project(hscara VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O3 -DNDEBUG")

option(HSCARA_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HSCARA_WERROR "Treat warnings as errors" OFF)

set(HS_WARN -Wall -Wextra -Wshadow -Wconversion -Wno-sign-conversion
            -Wstrict-prototypes -Wmissing-prototypes -Wpointer-arith)
if(HSCARA_WERROR)
  list(APPEND HS_WARN -Werror)
endif()
if(HSCARA_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# The physics must not depend on the compiler contracting a*b+c: results are
# reproducible across builds and the sanitizer job.
add_compile_options(-ffp-contract=off -fno-math-errno)
# --- floating-point contraction: none, whatever CFLAGS add (solvers block) ---
# GCC 12 on x86-64 fuses the SLP vectoriser's add/sub pairs (rotations, complex-like
# products) into vfmaddsub whenever the target has FMA (-march=native, -mfma, AVX-512),
# -ffp-contract=off notwithstanding. When the flags in force enable FMA, the SLP
# vectoriser is switched off for hscara's code, so every product and sum is rounded
# separately on every build (the loop vectoriser, which honours the flag, stays on). The
# same options go to the link step, where LTO generates the code. Clang honours
# -ffp-contract=off (and the STDC FP_CONTRACT pragma in common.h).
include(CheckCSourceCompiles)
check_c_source_compiles("
#if defined(__GNUC__) && !defined(__clang__) && (defined(__FMA__) || defined(__AVX512F__))
int main(void) { return 0; }
#else
#error no FMA under GCC
#endif" HS_GCC_WITH_FMA)
if(HS_GCC_WITH_FMA)
  add_compile_options(-fno-tree-slp-vectorize)
  add_link_options(-fno-tree-slp-vectorize)
endif()
add_link_options(-ffp-contract=off)
# --- end floating-point contraction block ---

# Whole-program optimisation lets the small per-component functions (orifice law, bulk
# modulus, valve stage) inline into the plant derivative across modules.
include(CheckIPOSupported)
check_ipo_supported(RESULT HS_IPO OUTPUT HS_IPO_MSG)
if(HS_IPO AND NOT HSCARA_SANITIZE)
  set(CMAKE_INTERPROCEDURAL_OPTIMIZATION ON)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(FYAML REQUIRED IMPORTED_TARGET libfyaml)
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)
find_package(SUNDIALS REQUIRED COMPONENTS cvode nvecserial sunlinsoldense sunmatrixdense)

# --- core: physics, sensing, control, trajectories, integration. No I/O. ---
file(GLOB HS_CORE_SRC CONFIGURE_DEPENDS
     src/util/*.c src/plant/*.c src/sense/*.c src/control/*.c src/traj/*.c src/sim/*.c)
add_library(hscara_core STATIC ${HS_CORE_SRC})
target_include_directories(hscara_core PUBLIC ${CMAKE_SOURCE_DIR}/include)
target_compile_options(hscara_core PRIVATE ${HS_WARN})
target_link_libraries(hscara_core PUBLIC SUNDIALS::cvode SUNDIALS::nvecserial
                      SUNDIALS::sunlinsoldense SUNDIALS::sunmatrixdense m)
# --- sparse BDF: SUNDIALS' KLU linear solver and SuiteSparse's KLU (solvers block) ---
# Optional: without them CVODE BDF falls back to its dense LU (scripts/setup.sh installs
# libsuitesparse-dev, so CI builds with KLU).
find_library(HS_SUNLINSOL_KLU sundials_sunlinsolklu)
find_library(HS_SUNMATRIX_SPARSE sundials_sunmatrixsparse)
find_library(HS_KLU_LIB klu)
find_path(HS_KLU_INCLUDE klu.h PATH_SUFFIXES suitesparse)
if(HS_SUNLINSOL_KLU AND HS_SUNMATRIX_SPARSE AND HS_KLU_LIB AND HS_KLU_INCLUDE)
  message(STATUS "hscara: CVODE BDF with sparse KLU (${HS_KLU_LIB})")
  target_compile_definitions(hscara_core PUBLIC HS_HAVE_KLU=1)
  target_include_directories(hscara_core PRIVATE ${HS_KLU_INCLUDE})
  target_link_libraries(hscara_core PUBLIC ${HS_SUNLINSOL_KLU} ${HS_SUNMATRIX_SPARSE}
                        ${HS_KLU_LIB})
else()
  message(STATUS "hscara: KLU not found, CVODE BDF uses its dense LU")
endif()
# --- end sparse BDF block ---

# --- io: scenario files, writers, figures. Depends on core, never the reverse. ---
file(GLOB HS_IO_SRC CONFIGURE_DEPENDS src/io/*.c)
if(HS_IO_SRC)
  add_library(hscara_io STATIC ${HS_IO_SRC})
  target_compile_options(hscara_io PRIVATE ${HS_WARN})
  target_link_libraries(hscara_io PUBLIC hscara_core PkgConfig::FYAML PkgConfig::MATIO
                        PkgConfig::PLPLOT)
  set(HS_IO_LIB hscara_io)
endif()

# --- command-line tool ---
file(GLOB HS_CLI_SRC CONFIGURE_DEPENDS src/cli/*.c)
if(HS_CLI_SRC)
  add_executable(hscara ${HS_CLI_SRC})
  target_compile_options(hscara PRIVATE ${HS_WARN})
  target_link_libraries(hscara PRIVATE ${HS_IO_LIB} hscara_core)
endif()

# --- benchmarks (programs that print figures; not tests) ---
file(GLOB HS_BENCH_SRC CONFIGURE_DEPENDS bench/*.c)
foreach(src ${HS_BENCH_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE ${HS_WARN})
  target_link_libraries(${name} PRIVATE ${HS_IO_LIB} hscara_core)
endforeach()

# --- tests: every tests/test_*.c is one ctest executable ---
enable_testing()
file(GLOB HS_TEST_SRC CONFIGURE_DEPENDS tests/test_*.c)
foreach(src ${HS_TEST_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} tests/testutil.c)
  target_compile_options(${name} PRIVATE ${HS_WARN} -Wno-missing-prototypes)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE ${HS_IO_LIB} hscara_core PkgConfig::CMOCKA)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES
    ENVIRONMENT "HSCARA_BIN=$<TARGET_FILE_DIR:${name}>;HSCARA_SRC=${CMAKE_SOURCE_DIR}"
    TIMEOUT 300)
endforeach()
