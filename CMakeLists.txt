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
  target_link_libraries(${name} PRIVATE hscara_core)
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

# ==== report, plot, fmu (issue 12): self-contained block ============================
# hscara_report: records read back (CSV/MAT), the HTML report with its browser assets
# embedded at build time. The page's plotting library (uPlot) comes from npm: installed
# into the build tree at configure time from web/package-lock.json, never committed.
# Without npm (or offline) the build still succeeds and `hscara report` says why it
# cannot write a page; its browser test skips.
find_program(HS_NPM npm)
find_program(HS_CHROMIUM NAMES chromium chromium-browser)
set(HS_WEB_DIR ${CMAKE_BINARY_DIR}/web)
set(HS_UPLOT_DIR ${HS_WEB_DIR}/node_modules/uplot)
if(HS_NPM AND NOT EXISTS ${HS_UPLOT_DIR}/dist/uPlot.iife.min.js)
  file(MAKE_DIRECTORY ${HS_WEB_DIR})
  configure_file(${CMAKE_SOURCE_DIR}/web/package.json ${HS_WEB_DIR}/package.json COPYONLY)
  configure_file(${CMAKE_SOURCE_DIR}/web/package-lock.json ${HS_WEB_DIR}/package-lock.json
                 COPYONLY)
  message(STATUS "report: npm ci (uPlot) in ${HS_WEB_DIR}")
  execute_process(COMMAND ${HS_NPM} ci --no-audit --no-fund --ignore-scripts
                  WORKING_DIRECTORY ${HS_WEB_DIR} RESULT_VARIABLE HS_NPM_RC
                  OUTPUT_QUIET ERROR_VARIABLE HS_NPM_ERR TIMEOUT 300)
  if(NOT HS_NPM_RC EQUAL 0)
    message(WARNING "report: npm ci failed (${HS_NPM_RC}): ${HS_NPM_ERR}")
  endif()
endif()
set(HS_ASSETS_C ${CMAKE_BINARY_DIR}/report_assets.c)
set(HS_ASSET_FILES report_js=${CMAKE_SOURCE_DIR}/web/report.js
                   report_css=${CMAKE_SOURCE_DIR}/web/report.css)
set(HS_ASSET_DEPS ${CMAKE_SOURCE_DIR}/web/report.js ${CMAKE_SOURCE_DIR}/web/report.css)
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
          -DUPLOT_VERSION=${HS_UPLOT_VERSION} -P ${CMAKE_SOURCE_DIR}/web/embed.cmake
  DEPENDS ${HS_ASSET_DEPS} ${CMAKE_SOURCE_DIR}/web/embed.cmake
  COMMENT "report: embedding the page's scripts and styles" VERBATIM)
file(GLOB HS_REPORT_SRC CONFIGURE_DEPENDS src/report/*.c src/fmu/export.c src/fmu/variables.c)
add_library(hscara_report STATIC ${HS_REPORT_SRC} ${HS_ASSETS_C})
target_include_directories(hscara_report PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_compile_options(hscara_report PRIVATE ${HS_WARN})
target_compile_definitions(hscara_report PRIVATE HS_HAVE_UPLOT=${HS_HAVE_UPLOT})
target_link_libraries(hscara_report PUBLIC hscara_io hscara_core)
target_link_libraries(hscara PRIVATE hscara_report)
foreach(t IN ITEMS test_report test_plot_cmd test_fmu)
  if(TARGET ${t})
    target_link_libraries(${t} PRIVATE hscara_report)
    set_property(TEST ${t} APPEND PROPERTY ENVIRONMENT
                 "HSCARA_CHROMIUM=${HS_CHROMIUM};HSCARA_HAVE_UPLOT=${HS_HAVE_UPLOT}")
  endif()
endforeach()
# hscara_plant.so: the FMU's binary. The plant, its RK4 run loop and the parameter
# registry compiled again as position-independent code into one module that needs only
# glibc (libc, libm): no SUNDIALS (CVODE is not used inside the FMU), no other library.
# Only the fmi2* functions are exported (hidden visibility), so two FMUs, or an FMU in a
# process that links hscara itself, never share a symbol.
file(GLOB HS_FMU_SRC CONFIGURE_DEPENDS src/util/*.c src/plant/*.c src/sense/*.c
     src/control/*.c src/traj/*.c)
add_library(hscara_plant MODULE ${HS_FMU_SRC} src/sim/rk4.c src/sim/run.c src/sim/scenarios.c
            src/io/param.c src/io/param_table.c src/fmu/variables.c src/fmu/fmu.c)
set_target_properties(hscara_plant PROPERTIES PREFIX "" POSITION_INDEPENDENT_CODE ON
                      C_VISIBILITY_PRESET hidden)
target_include_directories(hscara_plant PRIVATE ${CMAKE_SOURCE_DIR}/include ${CMAKE_SOURCE_DIR}/src)
target_compile_options(hscara_plant PRIVATE ${HS_WARN})
target_link_options(hscara_plant PRIVATE -Wl,--no-undefined -static-libgcc)
target_link_libraries(hscara_plant PRIVATE m)
add_dependencies(hscara hscara_plant)
if(TARGET test_fmu)
  add_dependencies(test_fmu hscara_plant)
  target_link_libraries(test_fmu PRIVATE ${CMAKE_DL_LIBS})
endif()
# ==== end of report, plot, fmu block ================================================
