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
  "HSCARA_VERSION_STRING=\"${PROJECT_VERSION}\";HSCARA_COMMIT_STRING=\"${HSCARA_COMMIT}\"")
message(STATUS "hscara ${PROJECT_VERSION}, commit ${HSCARA_COMMIT}")

# Fault injection (tests/faultinject/hs_fault.c): an LD_PRELOAD library that fails the
# N-th write/close/rename of chosen files; test_output runs every output path under it.
# Never sanitized itself (it only forwards calls), so it loads into either build.
add_library(hs_fault MODULE tests/faultinject/hs_fault.c)
target_compile_options(hs_fault PRIVATE -fno-sanitize=all)
target_link_options(hs_fault PRIVATE -fno-sanitize=all)
target_link_libraries(hs_fault PRIVATE ${CMAKE_DL_LIBS})
set_target_properties(hs_fault PROPERTIES PREFIX "" INTERPROCEDURAL_OPTIMIZATION OFF)
if(TARGET test_output)
  add_dependencies(test_output hs_fault hscara)
  set_tests_properties(test_output PROPERTIES ENVIRONMENT
    "HSCARA_BIN=$<TARGET_FILE_DIR:hscara>;HSCARA_SRC=${CMAKE_SOURCE_DIR};HSCARA_FAULT_SHIM=$<TARGET_FILE:hs_fault>")
endif()
# test_cli also tests the option parser itself.
if(TARGET test_cli)
  target_sources(test_cli PRIVATE src/cli/common.c)
endif()
# The CSV writer benchmark needs the io library.
if(TARGET csv_bench)
  target_link_libraries(csv_bench PRIVATE ${HS_IO_LIB})
endif()
# ==== outputs (end) ====
