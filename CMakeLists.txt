cmake_minimum_required(VERSION 3.18)
project(hscara VERSION 0.2.0 LANGUAGES C)

# hscara builds on its own or inside another project (add_subdirectory(hscara)): every
# path below is relative to this directory (PROJECT_SOURCE_DIR), never CMAKE_SOURCE_DIR.
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(HS_TOP ON)
else()
  set(HS_TOP OFF)
endif()

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(HS_TOP AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O3 -DNDEBUG")

option(HSCARA_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(HSCARA_WERROR "Treat warnings as errors" OFF)
option(HSCARA_LTO "Link-time optimisation of the hscara tool, benchmarks and tests (the \
installed libraries are never LTO objects)" ON)
option(HSCARA_BUILD_TESTS "Build the test suite (ctest)" ${HS_TOP})
option(HSCARA_BUILD_BENCH "Build the benchmark programs" ${HS_TOP})
option(HSCARA_BUILD_SHARED "Build (and install) the shared library libhscara.so" ON)
option(HSCARA_BUILD_STATIC "Build (and install) the static library libhscara.a" ON)
option(HSCARA_INSTALL "Generate install rules" ${HS_TOP})

include(GNUInstallDirs)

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
# The ensemble's lane kernels (src/sim/ensemble.c) are written in vector types with a
# target attribute each (AVX2, AVX-512F): no SLP vectoriser there on any flags (AVX-512F
# brings FMA), so that each lane rounds as the scalar code does.
if(CMAKE_C_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(src/sim/ensemble.c PROPERTIES COMPILE_OPTIONS
                              "-fno-tree-slp-vectorize")
endif()

# Whole-program optimisation lets the small per-component functions (orifice law, bulk
# modulus, valve stage) inline into the plant derivative across modules. It applies to
# every target made after this point except the installed libraries and their objects,
# which switch it off: LTO objects are compiler-version specific and clang cannot link
# GCC's (nor the reverse).
set(HS_LTO OFF)
if(HSCARA_LTO AND NOT HSCARA_SANITIZE)
  include(CheckIPOSupported)
  check_ipo_supported(RESULT HS_IPO OUTPUT HS_IPO_MSG)
  if(HS_IPO)
    set(HS_LTO ON)
  else()
    message(STATUS "hscara: no link-time optimisation: ${HS_IPO_MSG}")
  endif()
endif()
set(CMAKE_INTERPROCEDURAL_OPTIMIZATION ${HS_LTO})

# --- library dependencies -------------------------------------------------------------
# hs_pkg_dependency(PREFIX MODULE [OPTIONAL]) finds a pkg-config module as the target
# PkgConfig::PREFIX and records it, so that hscara.pc (Requires.private) and
# hscaraConfig.cmake (for the static library's link interface) name it too. Use it for
# every dependency of the libraries; link the target into HS_CORE_DEPS or HS_IO_DEPS.
find_package(PkgConfig REQUIRED)
set(HS_PC_REQUIRES "")
set(HS_CONFIG_DEPS "")
macro(hs_pkg_dependency prefix module)
  if("${ARGN}" STREQUAL "OPTIONAL")
    pkg_check_modules(${prefix} IMPORTED_TARGET ${module})
  else()
    pkg_check_modules(${prefix} REQUIRED IMPORTED_TARGET ${module})
  endif()
  if(${prefix}_FOUND)
    list(APPEND HS_PC_REQUIRES ${module})
    string(APPEND HS_CONFIG_DEPS
           "pkg_check_modules(${prefix} REQUIRED QUIET IMPORTED_TARGET ${module})\n")
  endif()
endmacro()

hs_pkg_dependency(YAML yaml-0.1)
# libmatio, PLplot, SQLite, LAPACKE and libzip are loaded on first use (src/io/matio_lazy.c,
# plplot_lazy.c, sqlite_lazy.c, src/sim/lapacke_lazy.c, src/fmu/zip_lazy.c; src/sim/lazy_lib.c):
# all but libmatio are still linked (the internal libraries' tests call them), and the tool
# and the shared library link with --as-needed, so that they load none of them at start.
# hs_soname finds the SONAME the loader opens.
function(hs_soname var lib dirs)
  find_library(HS_${var}_LIBFILE NAMES ${lib} HINTS ${dirs})
  get_filename_component(real "${HS_${var}_LIBFILE}" REALPATH)
  get_filename_component(real_name "${real}" NAME)
  string(REGEX MATCH "^lib${lib}\\.so\\.[0-9]+" soname "${real_name}")
  if(NOT soname)
    set(soname "lib${lib}.so")
  endif()
  set(HS_${var}_SONAME ${soname} PARENT_SCOPE)
endfunction()
# libmatio (and HDF5 with it) is loaded on first use (src/io/matio_lazy.c), not linked:
# only its header is needed here, and the SONAME the loader opens.
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
hs_soname(MATIO matio "${MATIO_LIBRARY_DIRS}")
message(STATUS "hscara: MAT files through ${HS_MATIO_SONAME}, loaded when first used")
set_source_files_properties(src/io/matio_lazy.c PROPERTIES COMPILE_DEFINITIONS
  "HS_MATIO_SONAME=\"${HS_MATIO_SONAME}\"")
hs_pkg_dependency(PLPLOT plplot)
hs_soname(PLPLOT plplot "${PLPLOT_LIBRARY_DIRS}")
set_source_files_properties(src/io/plplot_lazy.c PROPERTIES COMPILE_DEFINITIONS
  "HS_PLPLOT_SONAME=\"${HS_PLPLOT_SONAME}\"")
hs_pkg_dependency(LAPACKE lapacke)
hs_soname(LAPACKE lapacke "${LAPACKE_LIBRARY_DIRS}") # loaded on first use: src/sim/lapacke_lazy.c
set_source_files_properties(src/sim/lapacke_lazy.c PROPERTIES COMPILE_DEFINITIONS
  "HS_LAPACKE_SONAME=\"${HS_LAPACKE_SONAME}\"")
find_package(SUNDIALS REQUIRED COMPONENTS cvode nvecserial sunlinsoldense sunmatrixdense)
set(HS_SUNDIALS_TARGETS SUNDIALS::cvode SUNDIALS::nvecserial SUNDIALS::sunlinsoldense
                        SUNDIALS::sunmatrixdense)

set(HS_CORE_DEPS ${HS_SUNDIALS_TARGETS} PkgConfig::LAPACKE m ${CMAKE_DL_LIBS})
set(HS_IO_DEPS PkgConfig::YAML PkgConfig::PLPLOT ${CMAKE_DL_LIBS})

# --- sparse BDF: SUNDIALS' KLU linear solver and SuiteSparse's KLU (solvers block) ---
# Optional: without them CVODE BDF falls back to its dense LU (scripts/setup.sh installs
# libsuitesparse-dev, so CI builds with KLU). HS_CORE_DEFS / HS_CORE_PRIVATE_INCLUDES go
# to every build of the core's sources (installed objects and the LTO library).
set(HS_CORE_DEFS "")
set(HS_CORE_PRIVATE_INCLUDES "")
set(HS_PC_EXTRA_LIBS "")
find_library(HS_SUNLINSOL_KLU sundials_sunlinsolklu)
find_library(HS_SUNMATRIX_SPARSE sundials_sunmatrixsparse)
find_library(HS_KLU_LIB klu)
find_path(HS_KLU_INCLUDE klu.h PATH_SUFFIXES suitesparse)
if(HS_SUNLINSOL_KLU AND HS_SUNMATRIX_SPARSE AND HS_KLU_LIB AND HS_KLU_INCLUDE)
  message(STATUS "hscara: CVODE BDF with sparse KLU (${HS_KLU_LIB})")
  set(HS_CORE_DEFS HS_HAVE_KLU=1)
  set(HS_CORE_PRIVATE_INCLUDES ${HS_KLU_INCLUDE})
  list(APPEND HS_CORE_DEPS ${HS_SUNLINSOL_KLU} ${HS_SUNMATRIX_SPARSE} ${HS_KLU_LIB})
  set(HS_PC_EXTRA_LIBS "-lsundials_sunlinsolklu -lsundials_sunmatrixsparse -lklu ")
else()
  message(STATUS "hscara: KLU not found, CVODE BDF uses its dense LU")
endif()
# --- end sparse BDF block ---

# --- sources ---------------------------------------------------------------------------
# core: physics, sensing, control, trajectories, integration, linearisation. No I/O.
file(GLOB HS_CORE_SRC CONFIGURE_DEPENDS
     src/util/*.c src/plant/*.c src/sense/*.c src/control/*.c src/traj/*.c src/loop/*.c
     src/sim/*.c)
# io: scenario files, writers, figures. Depends on core, never the reverse.
file(GLOB HS_IO_SRC CONFIGURE_DEPENDS src/io/*.c src/study/*.c)
file(GLOB HS_PUBLIC_HEADERS CONFIGURE_DEPENDS include/hscara/*.h)

# The version, for C (hscara/version.h) and for hs_version().
configure_file(cmake/version.h.in ${PROJECT_BINARY_DIR}/include/hscara/version.h @ONLY)
configure_file(man/hscara.1.in ${PROJECT_BINARY_DIR}/hscara.1 @ONLY)
set(HS_VERSION_HEADER ${PROJECT_BINARY_DIR}/include/hscara/version.h)
set(HS_INCLUDE_DIRS $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)

# --- installed libraries: libhscara.so.MAJOR and libhscara.a, core + io in one ----------
# Compiled once, position independent and without LTO; both libraries take these objects.
foreach(part core io)
  string(TOUPPER ${part} PART)
  add_library(hscara_${part}_obj OBJECT ${HS_${PART}_SRC})
  set_target_properties(hscara_${part}_obj PROPERTIES POSITION_INDEPENDENT_CODE ON
                        INTERPROCEDURAL_OPTIMIZATION OFF)
  target_include_directories(hscara_${part}_obj PUBLIC ${HS_INCLUDE_DIRS})
  target_include_directories(hscara_${part}_obj PRIVATE ${MATIO_INCLUDE_DIRS})
  target_compile_options(hscara_${part}_obj PRIVATE ${HS_WARN})
  if(part STREQUAL "core")
    target_compile_definitions(hscara_core_obj PUBLIC ${HS_CORE_DEFS})
    target_include_directories(hscara_core_obj PRIVATE ${HS_CORE_PRIVATE_INCLUDES})
  endif()
  target_link_libraries(hscara_${part}_obj PRIVATE ${HS_${PART}_DEPS})
endforeach()
set(HS_LIB_OBJECTS $<TARGET_OBJECTS:hscara_core_obj> $<TARGET_OBJECTS:hscara_io_obj>)

# Exported symbols: exactly the hs_* functions declared in the public headers, read from
# them at build time (cmake/hscara_exports.cmake writes a linker version script), so a
# new public function is exported by declaring it and every internal one stays hidden.
set(HS_EXPORT_MAP ${PROJECT_BINARY_DIR}/hscara.map)
add_custom_command(OUTPUT ${HS_EXPORT_MAP}
  COMMAND ${CMAKE_COMMAND} "-DHEADERS=${HS_PUBLIC_HEADERS};${HS_VERSION_HEADER}"
          -DOUT=${HS_EXPORT_MAP} -P ${PROJECT_SOURCE_DIR}/cmake/hscara_exports.cmake
  DEPENDS ${HS_PUBLIC_HEADERS} ${HS_VERSION_HEADER} cmake/hscara_exports.cmake
  COMMENT "Export list of the public API (hscara.map)" VERBATIM)

set(HS_INSTALL_TARGETS "")
if(HSCARA_BUILD_SHARED)
  # The shared library is final code, so it can have link-time optimisation like the tool
  # (the plant derivative's per-component functions inline across modules: about 1.5-2x
  # on a continuous-control run through the library); it is compiled from source for
  # that. Without LTO it takes the objects above.
  if(HS_LTO)
    add_library(hscara_shared SHARED ${HS_CORE_SRC} ${HS_IO_SRC} ${HS_EXPORT_MAP})
    target_compile_options(hscara_shared PRIVATE ${HS_WARN})
    target_include_directories(hscara_shared PRIVATE ${MATIO_INCLUDE_DIRS})
    target_compile_definitions(hscara_shared PRIVATE ${HS_CORE_DEFS})
    target_include_directories(hscara_shared PRIVATE ${HS_CORE_PRIVATE_INCLUDES})
  else()
    add_library(hscara_shared SHARED ${HS_LIB_OBJECTS} ${HS_EXPORT_MAP})
  endif()
  set_target_properties(hscara_shared PROPERTIES OUTPUT_NAME hscara EXPORT_NAME hscara
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
    INTERPROCEDURAL_OPTIMIZATION ${HS_LTO} LINK_DEPENDS ${HS_EXPORT_MAP})
  target_include_directories(hscara_shared PUBLIC ${HS_INCLUDE_DIRS}
                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(hscara_shared PRIVATE ${HS_CORE_DEPS} ${HS_IO_DEPS})
  target_link_options(hscara_shared PRIVATE "LINKER:--version-script=${HS_EXPORT_MAP}"
                      "LINKER:--as-needed")
  if(NOT HSCARA_SANITIZE) # clang leaves the sanitizer runtime to the executable
    target_link_options(hscara_shared PRIVATE "LINKER:--no-undefined")
  endif()
  list(APPEND HS_INSTALL_TARGETS hscara_shared)
endif()
if(HSCARA_BUILD_STATIC)
  add_library(hscara_static STATIC ${HS_LIB_OBJECTS})
  set_target_properties(hscara_static PROPERTIES OUTPUT_NAME hscara
    EXPORT_NAME hscara_static INTERPROCEDURAL_OPTIMIZATION OFF)
  target_include_directories(hscara_static PUBLIC ${HS_INCLUDE_DIRS}
                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  # PRIVATE on a static library still puts them in its link interface ($<LINK_ONLY:>)
  target_link_libraries(hscara_static PRIVATE ${HS_CORE_DEPS} ${HS_IO_DEPS})
  list(APPEND HS_INSTALL_TARGETS hscara_static)
endif()
# The names a consumer uses, the same with add_subdirectory as with find_package.
if(HSCARA_BUILD_SHARED)
  add_library(hscara::hscara ALIAS hscara_shared)
elseif(HSCARA_BUILD_STATIC)
  add_library(hscara::hscara ALIAS hscara_static)
endif()
if(HSCARA_BUILD_STATIC)
  add_library(hscara::hscara_static ALIAS hscara_static)
endif()

# --- internal libraries for the tool, benchmarks and tests ------------------------------
# hscara_core and hscara_io: every internal symbol visible (tests use private headers).
# With LTO they are compiled again from source as LTO objects; without, they reuse the
# objects above.
foreach(part core io)
  string(TOUPPER ${part} PART)
  if(HS_LTO)
    add_library(hscara_${part} STATIC ${HS_${PART}_SRC})
    target_compile_options(hscara_${part} PRIVATE ${HS_WARN})
    target_include_directories(hscara_${part} PRIVATE ${MATIO_INCLUDE_DIRS})
  else()
    add_library(hscara_${part} STATIC $<TARGET_OBJECTS:hscara_${part}_obj>)
  endif()
  target_include_directories(hscara_${part} PUBLIC ${HS_INCLUDE_DIRS})
  target_link_libraries(hscara_${part} PUBLIC ${HS_${PART}_DEPS})
  if(part STREQUAL "core")
    target_compile_definitions(hscara_core PUBLIC ${HS_CORE_DEFS})
    target_include_directories(hscara_core PRIVATE ${HS_CORE_PRIVATE_INCLUDES})
  endif()
endforeach()
target_link_libraries(hscara_io PUBLIC hscara_core)
set(HS_IO_LIB hscara_io)

# --- real-time runner (hscara rt, src/rt): threads, sockets, shared memory and, when
# found, libmodbus; in the tool, its tests and benchmarks, not in the installed library ---
find_package(Threads REQUIRED)
file(GLOB HS_RT_SRC CONFIGURE_DEPENDS src/rt/*.c)
add_library(hscara_rt STATIC ${HS_RT_SRC})
target_compile_options(hscara_rt PRIVATE ${HS_WARN})
target_include_directories(hscara_rt PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(hscara_rt PUBLIC ${HS_IO_LIB} hscara_core Threads::Threads)
pkg_check_modules(MODBUS IMPORTED_TARGET libmodbus)
if(MODBUS_FOUND)
  message(STATUS "hscara: hscara rt --modbus with libmodbus ${MODBUS_VERSION}")
  target_compile_definitions(hscara_rt PRIVATE HS_HAVE_MODBUS=1)
  target_link_libraries(hscara_rt PRIVATE PkgConfig::MODBUS)
else()
  message(STATUS "hscara: libmodbus not found: hscara rt --modbus is unavailable and its "
                 "test skips (install libmodbus-dev)")
endif()

# --- command-line tool ---
file(GLOB HS_CLI_SRC CONFIGURE_DEPENDS src/cli/*.c)
add_executable(hscara ${HS_CLI_SRC})
target_compile_options(hscara PRIVATE ${HS_WARN})
target_link_libraries(hscara PRIVATE hscara_rt ${HS_IO_LIB} hscara_core)
# only the libraries the tool calls directly are loaded at start: PLplot and SQLite, which
# it loads on first use, are dropped from its dependencies (src/io/lazy_lib.h)
target_link_options(hscara PRIVATE "LINKER:--as-needed")

# --- benchmarks (programs that print figures; not tests) ---
if(HSCARA_BUILD_BENCH)
  file(GLOB HS_BENCH_SRC CONFIGURE_DEPENDS bench/*.c)
  foreach(src ${HS_BENCH_SRC})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_compile_options(${name} PRIVATE ${HS_WARN})
    target_link_libraries(${name} PRIVATE hscara_rt ${HS_IO_LIB} hscara_core)
  endforeach()
endif()

# --- tests: every tests/test_*.c is one ctest executable ---
if(HSCARA_BUILD_TESTS)
  enable_testing()
  pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka) # tests only: not installed
  file(GLOB HS_TEST_SRC CONFIGURE_DEPENDS tests/test_*.c)
  foreach(src ${HS_TEST_SRC})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src} tests/testutil.c)
    target_compile_options(${name} PRIVATE ${HS_WARN} -Wno-missing-prototypes)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests
                               ${PROJECT_SOURCE_DIR}/src)
    target_link_libraries(${name} PRIVATE ${HS_IO_LIB} hscara_core PkgConfig::CMOCKA)
    if(name MATCHES "^test_rt")
      target_link_libraries(${name} PRIVATE hscara_rt)
    endif()
    if(name MATCHES "^test_(io|output|cli)$") # they read MAT files back with matio itself
      target_link_libraries(${name} PRIVATE PkgConfig::MATIO)
    endif()
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES
      ENVIRONMENT "HSCARA_BIN=$<TARGET_FILE_DIR:${name}>;HSCARA_SRC=${PROJECT_SOURCE_DIR}"
      TIMEOUT 300)
  endforeach()

  # test_states_extra: the plant with one more state in each valve (HS_TEST_EXTRA_VALVE_STATE,
  # valve.h), the core compiled again for it: every consumer of the state table must see the
  # state from its declaration alone (tests/test_states.c). The parameter registry's files
  # serve testutil.c, as in the FMU's module.
  add_executable(test_states_extra tests/test_states.c tests/testutil.c ${HS_CORE_SRC}
                 src/io/param.c src/io/param_table.c src/study/keys.c)
  target_compile_definitions(test_states_extra PRIVATE HS_TEST_EXTRA_VALVE_STATE
                             HS_TEST_EXTRA_CONTROLLER_STATE ${HS_CORE_DEFS})
  target_compile_options(test_states_extra PRIVATE ${HS_WARN} -Wno-missing-prototypes)
  target_include_directories(test_states_extra PRIVATE ${HS_INCLUDE_DIRS} ${PROJECT_SOURCE_DIR}/tests
                             ${PROJECT_SOURCE_DIR}/src ${HS_CORE_PRIVATE_INCLUDES})
  set_target_properties(test_states_extra PROPERTIES INTERPROCEDURAL_OPTIMIZATION OFF)
  target_link_libraries(test_states_extra PRIVATE ${HS_CORE_DEPS} PkgConfig::CMOCKA)
  add_test(NAME test_states_extra COMMAND test_states_extra)
  set_tests_properties(test_states_extra PROPERTIES
    ENVIRONMENT "HSCARA_BIN=$<TARGET_FILE_DIR:test_states_extra>;HSCARA_SRC=${PROJECT_SOURCE_DIR}"
    TIMEOUT 300)

  # The public headers as a consumer sees them: hscara.h alone, C11 -pedantic, and (when
  # a C++ compiler exists) C++17 -pedantic; a header that is not C++-clean fails the build.
  add_library(hs_headers_c OBJECT tests/headers/headers_c.c)
  target_compile_options(hs_headers_c PRIVATE ${HS_WARN} -pedantic)
  target_include_directories(hs_headers_c PRIVATE ${HS_INCLUDE_DIRS})
  include(CheckLanguage)
  check_language(CXX)
  if(CMAKE_CXX_COMPILER)
    enable_language(CXX)
    add_library(hs_headers_cxx OBJECT tests/headers/headers_cxx.cpp)
    set_target_properties(hs_headers_cxx PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON
                          CXX_EXTENSIONS OFF)
    target_compile_options(hs_headers_cxx PRIVATE -Wall -Wextra -Wshadow -pedantic
                           $<$<BOOL:${HSCARA_WERROR}>:-Werror>)
    target_include_directories(hs_headers_cxx PRIVATE ${HS_INCLUDE_DIRS})
  else()
    message(STATUS "hscara: no C++ compiler: the C++ header check is skipped")
  endif()
  # hscara.h includes every public header; the shared library exports exactly the
  # functions they declare, each one defined.
  add_test(NAME library_umbrella_header COMMAND ${CMAKE_COMMAND}
           -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include/hscara -P
           ${PROJECT_SOURCE_DIR}/tests/check_umbrella.cmake)
  add_test(NAME library_layers
           COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
           -P ${PROJECT_SOURCE_DIR}/tests/check_layers.cmake)
  # the libraries loaded on first use are not among the tool's start-up libraries
  if(CMAKE_READELF AND NOT WIN32)
    add_test(NAME tool_lazy_libraries COMMAND ${CMAKE_COMMAND} -DREADELF=${CMAKE_READELF}
             -DTOOL=$<TARGET_FILE:hscara> -P ${PROJECT_SOURCE_DIR}/tests/check_lazy_libs.cmake)
  endif()
  if(HSCARA_BUILD_SHARED)
    add_test(NAME library_exports COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM}
             -DLIB=$<TARGET_FILE:hscara_shared> -DMAP=${HS_EXPORT_MAP}
             -DSONAME=libhscara.so.${PROJECT_VERSION_MAJOR}
             -P ${PROJECT_SOURCE_DIR}/tests/check_exports.cmake)
  endif()
  # the examples, against the shared library of this build (scripts/test.sh also builds
  # them against an installed copy)
  if(HSCARA_BUILD_SHARED)
    add_subdirectory(examples)
  endif()
  # the Python package's tests against this build's shared library (Debian's python3,
  # which has python3-numpy, -scipy, -pandas, -pytest; not under the sanitizers, whose
  # runtime a Python process does not load)
  find_program(HS_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
  find_program(HS_PYTHON python3)
  if(HS_PYTHON AND HSCARA_BUILD_SHARED AND NOT HSCARA_SANITIZE)
    execute_process(COMMAND ${HS_PYTHON} -c "import numpy, scipy, pytest"
                    RESULT_VARIABLE HS_PY_RC OUTPUT_QUIET ERROR_QUIET)
    if(HS_PY_RC EQUAL 0)
      add_test(NAME python_package COMMAND ${HS_PYTHON} -m pytest -q -p no:cacheprovider
               ${PROJECT_SOURCE_DIR}/python/tests)
      set_tests_properties(python_package PROPERTIES TIMEOUT 300 ENVIRONMENT
        "HSCARA_LIBRARY=$<TARGET_FILE:hscara_shared>;HSCARA_BIN=$<TARGET_FILE:hscara>;PYTHONPATH=${PROJECT_SOURCE_DIR}/python;PYTHONDONTWRITEBYTECODE=1")
    else()
      message(STATUS "hscara: ${HS_PYTHON} lacks numpy/scipy/pytest: the Python tests are "
                     "skipped (scripts/setup.sh installs them)")
    endif()
  endif()
  add_test(NAME manpage_commands COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:hscara>
           -DMAN=${PROJECT_BINARY_DIR}/hscara.1
           -P ${PROJECT_SOURCE_DIR}/tests/check_manpage.cmake)
endif()

# ==== report, plot, fmu (issue 12): self-contained block =====================# hscara_report: records read back (CSV/MAT), the HTML report with its browser assets
# embedded at build time. The page's plotting library (uPlot) comes from npm: installed
# into the build tree at configure time from web/package-lock.json, never committed.
# Without npm (or offline) the build still succeeds and `hscara report` says why it
# cannot write a page; its browser test skips.
find_program(HS_NPM npm)
find_program(HS_CHROMIUM NAMES chromium chromium-browser)
set(HS_WEB_DIR ${PROJECT_BINARY_DIR}/web)
set(HS_UPLOT_DIR ${HS_WEB_DIR}/node_modules/uplot)
if(HS_NPM AND NOT EXISTS ${HS_UPLOT_DIR}/dist/uPlot.iife.min.js)
  file(MAKE_DIRECTORY ${HS_WEB_DIR})
  configure_file(${PROJECT_SOURCE_DIR}/web/package.json ${HS_WEB_DIR}/package.json COPYONLY)
  configure_file(${PROJECT_SOURCE_DIR}/web/package-lock.json ${HS_WEB_DIR}/package-lock.json
                 COPYONLY)
  message(STATUS "report: npm ci (uPlot) in ${HS_WEB_DIR}")
  execute_process(COMMAND ${HS_NPM} ci --no-audit --no-fund --ignore-scripts
                  WORKING_DIRECTORY ${HS_WEB_DIR} RESULT_VARIABLE HS_NPM_RC
                  OUTPUT_QUIET ERROR_VARIABLE HS_NPM_ERR TIMEOUT 300)
  if(NOT HS_NPM_RC EQUAL 0)
    message(WARNING "report: npm ci failed (${HS_NPM_RC}): ${HS_NPM_ERR}")
  endif()
endif()
set(HS_ASSETS_C ${PROJECT_BINARY_DIR}/report_assets.c)
set(HS_ASSET_FILES page_js=${PROJECT_SOURCE_DIR}/web/page.js
                   report_js=${PROJECT_SOURCE_DIR}/web/report.js
                   study_js=${PROJECT_SOURCE_DIR}/web/study.js
                   report_css=${PROJECT_SOURCE_DIR}/web/report.css)
set(HS_ASSET_DEPS ${PROJECT_SOURCE_DIR}/web/page.js ${PROJECT_SOURCE_DIR}/web/report.js
                  ${PROJECT_SOURCE_DIR}/web/study.js ${PROJECT_SOURCE_DIR}/web/report.css)
if(EXISTS ${HS_UPLOT_DIR}/dist/uPlot.iife.min.js)
  set(HS_HAVE_UPLOT 1)
  file(READ ${HS_UPLOT_DIR}/package.json HS_UPLOT_PKG)
  string(REGEX MATCH "\"version\": *\"([^\"]+)\"" _m "${HS_UPLOT_PKG}")
  set(HS_UPLOT_VERSION ${CMAKE_MATCH_1})
  list(APPEND HS_ASSET_FILES uplot_js=${HS_UPLOT_DIR}/dist/uPlot.iife.min.js
              uplot_css=${HS_UPLOT_DIR}/dist/uPlot.min.css uplot_license=${HS_UPLOT_DIR}/LICENSE)
  list(APPEND HS_ASSET_DEPS ${HS_UPLOT_DIR}/dist/uPlot.iife.min.js)
else()
  set(HS_HAVE_UPLOT 0)
  set(HS_UPLOT_VERSION "")
  message(STATUS "report: uPlot not installed (npm missing or failed): hscara report disabled")
endif()
string(REPLACE ";" "|" HS_ASSET_FILES_ARG "${HS_ASSET_FILES}")
add_custom_command(OUTPUT ${HS_ASSETS_C}
  COMMAND ${CMAKE_COMMAND} -DOUT=${HS_ASSETS_C} "-DFILES=${HS_ASSET_FILES_ARG}"
          -DUPLOT_VERSION=${HS_UPLOT_VERSION} -P ${PROJECT_SOURCE_DIR}/web/embed.cmake
  DEPENDS ${HS_ASSET_DEPS} ${PROJECT_SOURCE_DIR}/web/embed.cmake
  COMMENT "report: embedding the page's scripts and styles" VERBATIM)
file(GLOB HS_REPORT_SRC CONFIGURE_DEPENDS src/report/*.c src/fmu/export.c src/fmu/variables.c
     src/fmu/zip_lazy.c)
add_library(hscara_report STATIC ${HS_REPORT_SRC} ${HS_ASSETS_C})
target_include_directories(hscara_report PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_include_directories(hscara_report PRIVATE ${MATIO_INCLUDE_DIRS})
target_compile_options(hscara_report PRIVATE ${HS_WARN})
target_compile_definitions(hscara_report PRIVATE HS_HAVE_UPLOT=${HS_HAVE_UPLOT})
target_link_libraries(hscara_report PUBLIC hscara_io hscara_core)
# zlib: a compressed MAT variable is inflated to check its structure (src/report/mat_check.c)
pkg_check_modules(ZLIB REQUIRED IMPORTED_TARGET zlib)
target_link_libraries(hscara_report PRIVATE PkgConfig::ZLIB)
target_link_libraries(hscara PRIVATE hscara_report)
# The FMU archive is packed in memory with libzip (Debian libzip-dev; no zip program, no
# shell). Optional: without it `hscara fmu` says why it cannot, and its tests skip.
pkg_check_modules(LIBZIP IMPORTED_TARGET libzip)
if(LIBZIP_FOUND)
  set(HS_HAVE_LIBZIP 1)
  # linked for its headers and the tests, loaded on first use (src/fmu/zip_lazy.c)
  target_link_libraries(hscara_report PRIVATE PkgConfig::LIBZIP)
  hs_soname(ZIP zip "${LIBZIP_LIBRARY_DIRS}")
  set_source_files_properties(src/fmu/zip_lazy.c PROPERTIES COMPILE_DEFINITIONS
    "HS_ZIP_SONAME=\"${HS_ZIP_SONAME}\"")
else()
  set(HS_HAVE_LIBZIP 0)
  message(STATUS "fmu: libzip not found: hscara fmu disabled (scripts/setup.sh installs "
                 "libzip-dev)")
endif()
target_compile_definitions(hscara_report PRIVATE HS_HAVE_LIBZIP=${HS_HAVE_LIBZIP})
foreach(t IN ITEMS test_report test_plot_cmd test_fmu test_fmu_variants test_cli test_outputs_special)
  if(TARGET ${t})
    target_link_libraries(${t} PRIVATE hscara_report)
    set_property(TEST ${t} APPEND PROPERTY ENVIRONMENT
                 "HSCARA_CHROMIUM=${HS_CHROMIUM};HSCARA_HAVE_UPLOT=${HS_HAVE_UPLOT};HSCARA_HAVE_LIBZIP=${HS_HAVE_LIBZIP}")
  endif()
endforeach()

# hscara_plant.so: the FMU's binary. The plant, its RK4 run loop and the parameter
# registry compiled again as position-independent code into one module that needs only
# glibc (libc, libm): no SUNDIALS (CVODE is not used inside the FMU), no other library.
# Only the fmi2* functions are exported (hidden visibility), so two FMUs, or an FMU in a
# process that links hscara itself, never share a symbol.
file(GLOB HS_FMU_SRC CONFIGURE_DEPENDS src/util/*.c src/plant/*.c src/sense/*.c src/loop/*.c
     src/control/*.c src/traj/*.c)
list(FILTER HS_FMU_SRC EXCLUDE REGEX "/bigbuf\\.c$") # mmap: the experiment's, not the FMU's
list(APPEND HS_FMU_SRC ${PROJECT_SOURCE_DIR}/src/sim/rk4.c ${PROJECT_SOURCE_DIR}/src/sim/run.c
     ${PROJECT_SOURCE_DIR}/src/sim/modes.c ${PROJECT_SOURCE_DIR}/src/sim/scenarios.c
     ${PROJECT_SOURCE_DIR}/src/io/param.c ${PROJECT_SOURCE_DIR}/src/io/param_table.c
     ${PROJECT_SOURCE_DIR}/src/study/keys.c ${PROJECT_SOURCE_DIR}/src/fmu/variables.c
     ${PROJECT_SOURCE_DIR}/src/fmu/fmu.c)
add_library(hscara_plant MODULE ${HS_FMU_SRC})
set_target_properties(hscara_plant PROPERTIES PREFIX "" POSITION_INDEPENDENT_CODE ON
                      C_VISIBILITY_PRESET hidden)
target_include_directories(hscara_plant PRIVATE ${PROJECT_SOURCE_DIR}/include
                           ${PROJECT_BINARY_DIR}/include ${PROJECT_SOURCE_DIR}/src)
target_compile_options(hscara_plant PRIVATE ${HS_WARN})
target_link_options(hscara_plant PRIVATE -static-libgcc)
if(NOT HSCARA_SANITIZE) # clang leaves the sanitizer runtime to the executable
  target_link_options(hscara_plant PRIVATE -Wl,--no-undefined)
endif()
target_link_libraries(hscara_plant PRIVATE m)
add_dependencies(hscara hscara_plant)
# The source FMU's sources/ (cmake/fmu_sources.cmake): the same files, flat, beside hscara
# as hscara_fmu_sources/, which hscara fmu packs with a buildDescription.xml.
set(HS_FMU_SOURCES_DIR ${PROJECT_BINARY_DIR}/hscara_fmu_sources)
set(HS_FMU_REL "")
foreach(f IN LISTS HS_FMU_SRC)
  file(RELATIVE_PATH r ${PROJECT_SOURCE_DIR} ${f})
  list(APPEND HS_FMU_REL ${r})
endforeach()
string(REPLACE ";" "|" HS_FMU_REL_ARG "${HS_FMU_REL}")
file(GLOB HS_FMU_HEADERS CONFIGURE_DEPENDS include/hscara/*.h src/*/*.h)
add_custom_command(OUTPUT ${HS_FMU_SOURCES_DIR}/FILES.txt
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DBIN=${PROJECT_BINARY_DIR}
          -DOUT=${HS_FMU_SOURCES_DIR} "-DFILES=${HS_FMU_REL_ARG}"
          -P ${PROJECT_SOURCE_DIR}/cmake/fmu_sources.cmake
  DEPENDS ${HS_FMU_SRC} ${HS_FMU_HEADERS} ${PROJECT_BINARY_DIR}/include/hscara/version.h
          ${PROJECT_SOURCE_DIR}/cmake/fmu_sources.cmake
  COMMENT "fmu: the source FMU's sources/" VERBATIM)
add_custom_target(hscara_fmu_sources DEPENDS ${HS_FMU_SOURCES_DIR}/FILES.txt)
add_dependencies(hscara hscara_fmu_sources)
# The FMU's binaries/win64: those sources cross-compiled with Debian's mingw-w64
# (gcc-mingw-w64-x86-64, installed by scripts/setup.sh) into hscara_plant.dll beside hscara,
# which hscara fmu then packs; and the tests' importer built the same way, run under wine64.
# Optional: without the cross-compiler the FMU has no win64 binary and its test skips.
find_program(HS_MINGW_CC x86_64-w64-mingw32-gcc)
find_program(HS_WINE64 wine64 PATHS /usr/lib/wine NO_DEFAULT_PATH)
find_program(HS_WINE64 wine64)
set(HS_HAVE_WIN64 0)
if(HS_MINGW_CC)
  set(HS_HAVE_WIN64 1)
  set(HS_FMU_FLAT_C "")
  foreach(r IN LISTS HS_FMU_REL) # the flat names of cmake/fmu_sources.cmake
    string(REGEX REPLACE "^src/([^/]+)/([^/]+)$" "${HS_FMU_SOURCES_DIR}/\\1_\\2" flat ${r})
    list(APPEND HS_FMU_FLAT_C ${flat})
  endforeach()
  # __USE_MINGW_ANSI_STDIO: mingw's printf, which knows %zu (msvcrt's does not)
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/hscara_plant.dll
    COMMAND ${HS_MINGW_CC} -std=c11 -O2 -shared -D__USE_MINGW_ANSI_STDIO=1 -static-libgcc
            -o ${PROJECT_BINARY_DIR}/hscara_plant.dll ${HS_FMU_FLAT_C} -lm
    DEPENDS ${HS_FMU_SOURCES_DIR}/FILES.txt
    COMMENT "fmu: binaries/win64 (mingw-w64)" VERBATIM)
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/fmu_drive.exe
    COMMAND ${HS_MINGW_CC} -std=c11 -O2 -DFMU_DRIVE_MAIN -D__USE_MINGW_ANSI_STDIO=1
            -o ${PROJECT_BINARY_DIR}/fmu_drive.exe ${PROJECT_SOURCE_DIR}/tests/fmu_drive.c
    DEPENDS ${PROJECT_SOURCE_DIR}/tests/fmu_drive.c ${PROJECT_SOURCE_DIR}/tests/fmu_drive.h
    COMMENT "fmu: the tests' importer for win64 (mingw-w64)" VERBATIM)
  add_custom_target(hscara_plant_win64 ALL DEPENDS ${PROJECT_BINARY_DIR}/hscara_plant.dll
                    ${PROJECT_BINARY_DIR}/fmu_drive.exe)
  add_dependencies(hscara hscara_plant_win64)
else()
  message(STATUS "fmu: x86_64-w64-mingw32-gcc not found: no binaries/win64 in the FMU "
                 "(scripts/setup.sh installs gcc-mingw-w64-x86-64)")
endif()
foreach(t IN ITEMS test_fmu test_fmu_variants)
  if(TARGET ${t})
    add_dependencies(${t} hscara_plant)
    target_link_libraries(${t} PRIVATE ${CMAKE_DL_LIBS})
  endif()
endforeach()
if(TARGET fmu_bench) # loads an FMU's binary
  target_link_libraries(fmu_bench PRIVATE ${CMAKE_DL_LIBS})
endif()
if(TARGET test_fmu_variants) # the independent importer (tests/fmu_drive.h); one ctest a part
  target_sources(test_fmu_variants PRIVATE tests/fmu_drive.c)
  foreach(part line-full deboning parameters sources win64)
    add_test(NAME test_fmu_variants_${part} COMMAND test_fmu_variants ${part})
    set_tests_properties(test_fmu_variants_${part} PROPERTIES TIMEOUT 300 ENVIRONMENT
      "HSCARA_BIN=$<TARGET_FILE_DIR:test_fmu_variants>;HSCARA_HAVE_LIBZIP=${HS_HAVE_LIBZIP};HSCARA_HAVE_WIN64=${HS_HAVE_WIN64};HSCARA_WINE64=${HS_WINE64}")
  endforeach()
endif()
# ==== end of report, plot, fmu block ================================================

# ==== outputs: provenance, fault injection, CSV benchmark, Python tests (begin) ====
# Version and commit for every output's provenance, on src/io/provenance.c only (a new
# commit recompiles one file). The commit is `git describe` of the configure-time tree
# ("-dirty" with uncommitted changes, "unknown" outside git); moving HEAD re-runs CMake.
set(HSCARA_COMMIT "unknown")
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty --abbrev=7 --exclude=*
                  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR} RESULT_VARIABLE hs_git_rc
                  OUTPUT_VARIABLE hs_git_out OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(hs_git_rc EQUAL 0 AND hs_git_out)
    set(HSCARA_COMMIT "${hs_git_out}")
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --git-path HEAD --git-path index
                            --git-path packed-refs
                    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                    OUTPUT_VARIABLE hs_git_paths OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    execute_process(COMMAND ${GIT_EXECUTABLE} symbolic-ref -q HEAD
                    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                    OUTPUT_VARIABLE hs_git_ref OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    if(hs_git_ref)
      execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --git-path ${hs_git_ref}
                      WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                      OUTPUT_VARIABLE hs_git_ref_path OUTPUT_STRIP_TRAILING_WHITESPACE
                      ERROR_QUIET)
      string(APPEND hs_git_paths "\n${hs_git_ref_path}")
    endif()
    string(REPLACE "\n" ";" hs_git_paths "${hs_git_paths}")
    foreach(p ${hs_git_paths})
      get_filename_component(p "${p}" ABSOLUTE BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
      if(EXISTS "${p}")
        set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${p}")
      endif()
    endforeach()
  endif()
endif()
set_source_files_properties(src/io/provenance.c PROPERTIES COMPILE_DEFINITIONS
  "HSCARA_COMMIT_STRING=\"${HSCARA_COMMIT}\"")
message(STATUS "hscara ${PROJECT_VERSION}, commit ${HSCARA_COMMIT}")

# Fault injection (tests/faultinject/hs_fault.c): an LD_PRELOAD library that fails the
# N-th write/close/rename of chosen files; test_output runs every output path under it.
# Never sanitized itself (it only forwards calls), so it loads into either build.
if(TARGET test_output)
  add_library(hs_fault MODULE tests/faultinject/hs_fault.c)
  target_compile_options(hs_fault PRIVATE -fno-sanitize=all)
  target_link_options(hs_fault PRIVATE -fno-sanitize=all)
  target_link_libraries(hs_fault PRIVATE ${CMAKE_DL_LIBS})
  set_target_properties(hs_fault PROPERTIES PREFIX "" INTERPROCEDURAL_OPTIMIZATION OFF)
  add_dependencies(test_output hs_fault hscara)
  set_property(TEST test_output APPEND PROPERTY ENVIRONMENT
               "HSCARA_FAULT_SHIM=$<TARGET_FILE:hs_fault>")
  # FIFOs, devices, links, signals and full disks as destinations (docs/io.md)
  if(TARGET test_outputs_special)
    add_dependencies(test_outputs_special hs_fault hscara)
    set_property(TEST test_outputs_special APPEND PROPERTY ENVIRONMENT
                 "HSCARA_FAULT_SHIM=$<TARGET_FILE:hs_fault>")
  endif()
endif()
# test_cli also tests the option parser itself.
if(TARGET test_cli)
  target_sources(test_cli PRIVATE src/cli/common.c)
endif()
# The CSV writer benchmark needs the io library.
if(TARGET csv_bench)
  target_link_libraries(csv_bench PRIVATE ${HS_IO_LIB})
endif()
# tests/python/test_provenance.py: the outputs read by pandas and SciPy (Debian's
# python3-pytest, -pandas, -scipy, installed by scripts/setup.sh). Not in the sanitizer
# build (its tool's leak checker would need the font-cache suppressions in Python).
if(HSCARA_BUILD_TESTS)
  find_program(HS_PROV_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
  find_program(HS_PROV_PYTHON python3)
  set(hs_prov_missing "python3")
  if(HS_PROV_PYTHON)
    execute_process(COMMAND ${HS_PROV_PYTHON} -c "import pytest, pandas, scipy.io, numpy"
                    RESULT_VARIABLE hs_prov_rc OUTPUT_QUIET ERROR_QUIET)
    set(hs_prov_missing "python3 with pytest, pandas and scipy")
    if(hs_prov_rc EQUAL 0)
      set(hs_prov_missing "")
    endif()
  endif()
  if(HSCARA_SANITIZE)
    message(STATUS "hscara: test_provenance (Python) runs in the Release build only")
  elseif(hs_prov_missing)
    message(STATUS "hscara: test_provenance skipped: no ${hs_prov_missing} "
                   "(scripts/setup.sh installs them)")
  else()
    add_test(NAME test_provenance COMMAND ${HS_PROV_PYTHON} -m pytest -q -p no:cacheprovider
             ${PROJECT_SOURCE_DIR}/tests/python/test_provenance.py)
    set_tests_properties(test_provenance PROPERTIES TIMEOUT 300 ENVIRONMENT
      "HSCARA_BIN=$<TARGET_FILE:hscara>;PYTHONDONTWRITEBYTECODE=1")
    # tests/python/test_learn_report.py: the cycle's summary, compare with learning and the
    # robustness table against numpy and sqlite3; one ctest per group, each a few seconds
    foreach(hs_lr summary compare robustness)
      add_test(NAME test_learn_report_${hs_lr} COMMAND ${HS_PROV_PYTHON} -m pytest -q
               -p no:cacheprovider -k ${hs_lr} ${PROJECT_SOURCE_DIR}/tests/python/test_learn_report.py)
      set_tests_properties(test_learn_report_${hs_lr} PROPERTIES TIMEOUT 120 ENVIRONMENT
        "HSCARA_BIN=$<TARGET_FILE:hscara>;PYTHONDONTWRITEBYTECODE=1")
    endforeach()
  endif()
endif()
# ==== outputs (end) ====
# tests/python/test_rt_modbus.py: hscara rt --modbus against pymodbus, a real Modbus TCP
# client (Debian's python3-pymodbus, installed by scripts/setup.sh), on the loopback.
if(HSCARA_BUILD_TESTS)
  set(hs_mb_missing "")
  if(NOT MODBUS_FOUND)
    set(hs_mb_missing "libmodbus (libmodbus-dev)")
  elseif(NOT HS_PROV_PYTHON)
    set(hs_mb_missing "python3")
  else()
    execute_process(COMMAND ${HS_PROV_PYTHON} -c "import pytest, pandas, pymodbus.client"
                    RESULT_VARIABLE hs_mb_rc OUTPUT_QUIET ERROR_QUIET)
    if(NOT hs_mb_rc EQUAL 0)
      set(hs_mb_missing "python3 with pytest, pandas and pymodbus (python3-pymodbus, "
                        "python3-serial-asyncio)")
    endif()
  endif()
  if(hs_mb_missing)
    message(STATUS "hscara: test_rt_modbus skipped: no ${hs_mb_missing}")
  else()
    add_test(NAME test_rt_modbus COMMAND ${HS_PROV_PYTHON} -m pytest -q -p no:cacheprovider
             ${PROJECT_SOURCE_DIR}/tests/python/test_rt_modbus.py)
    set_tests_properties(test_rt_modbus PROPERTIES TIMEOUT 120 ENVIRONMENT
      "HSCARA_BIN=$<TARGET_FILE:hscara>;PYTHONDONTWRITEBYTECODE=1")
  endif()
endif()

# --- fuzz targets (libFuzzer, clang only; scripts/test.sh builds them in build-fuzz) ---
# The libraries get coverage instrumentation; each target runs as one ctest test with a
# fixed seed and number of runs (tests/fuzz/run.sh), labelled "fuzz".
option(HSCARA_FUZZ "Build and register the libFuzzer targets of tests/fuzz (clang)" OFF)
set(HSCARA_FUZZ_RUNS_SCENARIO 100000 CACHE STRING "fuzz_scenario: executions per ctest run")
set(HSCARA_FUZZ_RUNS_SET 100000 CACHE STRING "fuzz_set: executions per ctest run")
set(HSCARA_FUZZ_RUNS_STUDY 40000 CACHE STRING "fuzz_study: executions per ctest run")
set(HSCARA_FUZZ_RUNS_RECORD 100000 CACHE STRING "fuzz_record: executions per ctest run")
set(HSCARA_FUZZ_RUNS_RESULTSDB 20000 CACHE STRING "fuzz_resultsdb: executions per ctest run")
if(HSCARA_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "HSCARA_FUZZ needs clang: configure with -DCMAKE_C_COMPILER=clang")
  endif()
  # coverage instrumentation of every object the targets link (the internal libraries
  # reuse the installed libraries' objects when LTO is off, as it is under the sanitizers)
  foreach(t hscara_core_obj hscara_io_obj hscara_core hscara_io hscara_report)
    target_compile_options(${t} PRIVATE -fsanitize=fuzzer-no-link)
  endforeach()
  foreach(kind scenario set study record resultsdb)
    string(TOUPPER ${kind} KIND)
    add_executable(fuzz_${kind} tests/fuzz/fuzz_${kind}.c)
    target_include_directories(fuzz_${kind} PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_compile_options(fuzz_${kind} PRIVATE ${HS_WARN} -fsanitize=fuzzer)
    target_link_options(fuzz_${kind} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${kind} PRIVATE ${HS_IO_LIB} hscara_core)
    if(kind STREQUAL "record") # the record reader is the report's (src/report/record.c)
      target_link_libraries(fuzz_${kind} PRIVATE hscara_report)
    endif()
    add_test(NAME fuzz_${kind}
             COMMAND bash ${PROJECT_SOURCE_DIR}/tests/fuzz/run.sh $<TARGET_FILE:fuzz_${kind}>
                     ${kind} $<TARGET_FILE:hscara> ${HSCARA_FUZZ_RUNS_${KIND}})
    set_tests_properties(fuzz_${kind} PROPERTIES LABELS fuzz TIMEOUT 400)
  endforeach()
endif()
# ==== studies layer (src/study, part of the io sources above) ====
# Self-contained block: SQLite and NLopt are required (scripts/setup.sh installs them),
# linked into the libraries here; MPI is optional (HSCARA_MPI, on when MPI is found) and
# only in the tool, so that the libraries never pull in an MPI runtime.
hs_pkg_dependency(SQLITE3 sqlite3)
hs_soname(SQLITE sqlite3 "${SQLITE3_LIBRARY_DIRS}")
set_source_files_properties(src/io/sqlite_lazy.c PROPERTIES COMPILE_DEFINITIONS
  "HS_SQLITE_SONAME=\"${HS_SQLITE_SONAME}\"")
message(STATUS "hscara: ${HS_PLPLOT_SONAME} and ${HS_SQLITE_SONAME} loaded when first used")
hs_pkg_dependency(NLOPT nlopt)
# study files are read with the scenario files' reader (src/io/yamltree.c, libyaml)
set(HS_STUDY_DEPS PkgConfig::SQLITE3 PkgConfig::NLOPT)
target_link_libraries(hscara_io_obj PRIVATE ${HS_STUDY_DEPS})
target_link_libraries(hscara_io PUBLIC ${HS_STUDY_DEPS})
foreach(t hscara_shared hscara_static)
  if(TARGET ${t})
    target_link_libraries(${t} PRIVATE ${HS_STUDY_DEPS})
  endif()
endforeach()
option(HSCARA_MPI "Build the MPI sweep driver into the tool when MPI is found" ON)
set(HS_HAVE_MPI OFF)
if(HSCARA_MPI)
  find_package(MPI COMPONENTS C QUIET)
  if(MPI_C_FOUND)
    set(HS_HAVE_MPI ON)
  endif()
endif()
message(STATUS "hscara: MPI sweep driver: ${HS_HAVE_MPI}")
target_sources(hscara PRIVATE src/study/mpi/mpi_exec.c)
target_include_directories(hscara PRIVATE ${PROJECT_SOURCE_DIR}/src)
if(HS_HAVE_MPI)
  # the MPI calls are a module the tool loads only under mpirun (src/study/mpi/mpi_glue.h):
  # next to the tool in the build tree, in LIBDIR/hscara when installed
  add_library(hscara_mpi MODULE src/study/mpi/mpi_glue.c)
  set_target_properties(hscara_mpi PROPERTIES PREFIX "" OUTPUT_NAME hscara_mpi
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}
                        LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
  target_compile_options(hscara_mpi PRIVATE ${HS_WARN})
  target_link_libraries(hscara_mpi PRIVATE MPI::MPI_C)
  add_dependencies(hscara hscara_mpi)
  install(TARGETS hscara_mpi LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/hscara)
  target_compile_definitions(hscara PRIVATE HSCARA_HAVE_MPI=1
    "HS_MPI_MODULE_INSTALLED=\"${CMAKE_INSTALL_FULL_LIBDIR}/hscara/hscara_mpi.so\"")
  target_link_libraries(hscara PRIVATE ${CMAKE_DL_LIBS})
  if(HSCARA_BUILD_TESTS AND NOT HSCARA_SANITIZE AND TEST test_study_sweep)
    set_property(TEST test_study_sweep APPEND PROPERTY ENVIRONMENT
                 "HSCARA_MPIRUN=${MPIEXEC_EXECUTABLE}")
  endif()
endif()
if(TARGET study_bench)
  target_link_libraries(study_bench PRIVATE hscara_io)
endif()
# ==== end of the studies block ====

# --- install: libraries, headers, hscara.pc, the CMake package, the tool, the man page ---
# (keep this section last: it reads the dependency lists that the blocks above fill)
if(HSCARA_INSTALL)
  include(CMakePackageConfigHelpers)
  set(HS_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/hscara)
  install(TARGETS ${HS_INSTALL_TARGETS} EXPORT hscaraTargets
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(TARGETS hscara RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(FILES ${HS_PUBLIC_HEADERS} ${HS_VERSION_HEADER}
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/hscara)
  install(FILES ${PROJECT_BINARY_DIR}/hscara.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
  install(FILES LICENSE docs/licences.md docs/api.md
          DESTINATION ${CMAKE_INSTALL_DOCDIR})
  install(EXPORT hscaraTargets NAMESPACE hscara:: DESTINATION ${HS_CMAKE_DIR})
  configure_package_config_file(cmake/hscaraConfig.cmake.in
    ${PROJECT_BINARY_DIR}/hscaraConfig.cmake INSTALL_DESTINATION ${HS_CMAKE_DIR})
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/hscaraConfigVersion.cmake
    COMPATIBILITY SameMajorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/hscaraConfig.cmake
          ${PROJECT_BINARY_DIR}/hscaraConfigVersion.cmake DESTINATION ${HS_CMAKE_DIR})

  # hscara.pc, relocatable (prefix from the file's own place): `cmake --install --prefix
  # P` may put it anywhere. SUNDIALS ships no .pc files: its libraries are named directly.
  file(RELATIVE_PATH HS_PC_TO_PREFIX /p/${CMAKE_INSTALL_LIBDIR}/pkgconfig /p)
  string(REGEX REPLACE "/$" "" HS_PC_TO_PREFIX "${HS_PC_TO_PREFIX}")
  set(HS_PC_LIBS_PRIVATE "")
  foreach(t ${HS_SUNDIALS_TARGETS})
    string(REPLACE "SUNDIALS::" "-lsundials_" lib ${t})
    string(APPEND HS_PC_LIBS_PRIVATE "${lib} ")
  endforeach()
  string(APPEND HS_PC_LIBS_PRIVATE "${HS_PC_EXTRA_LIBS}-lm")
  string(REPLACE ";" " " HS_PC_REQUIRES_TEXT "${HS_PC_REQUIRES}")
  configure_file(cmake/hscara.pc.in ${PROJECT_BINARY_DIR}/hscara.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/hscara.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

  # the Python package, into Debian's path for the prefix's Python modules, with the
  # installed library's place relative to it (python/hscara/_lib.py reads _paths.py)
  if(HSCARA_BUILD_SHARED)
    set(HS_PY_DIR lib/python3/dist-packages/hscara)
    file(RELATIVE_PATH HS_PY_TO_LIB /p/${HS_PY_DIR}
         /p/${CMAKE_INSTALL_LIBDIR}/libhscara.so.${PROJECT_VERSION_MAJOR})
    file(WRITE ${PROJECT_BINARY_DIR}/python/_paths.py
         "# written by cmake --install: libhscara relative to this package\n"
         "LIBRARY = \"${HS_PY_TO_LIB}\"\n")
    file(GLOB HS_PY_SRC ${PROJECT_SOURCE_DIR}/python/hscara/*.py)
    install(FILES ${HS_PY_SRC} ${PROJECT_BINARY_DIR}/python/_paths.py DESTINATION ${HS_PY_DIR})
  endif()
endif()
