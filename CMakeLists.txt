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

# ==== studies layer (src/study): sweeps, optimisation, results databases ====
# Self-contained block: SQLite and NLopt are required (scripts/setup.sh installs them);
# MPI is optional (HSCARA_MPI, on when OpenMPI is found): `mpirun -n K hscara sweep`.
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt)
option(HSCARA_MPI "Build the MPI sweep driver when MPI is found" ON)
set(HS_HAVE_MPI OFF)
if(HSCARA_MPI)
  find_package(MPI COMPONENTS C QUIET)
  if(MPI_C_FOUND)
    set(HS_HAVE_MPI ON)
  endif()
endif()
message(STATUS "hscara: MPI sweep driver: ${HS_HAVE_MPI}")
file(GLOB HS_STUDY_SRC CONFIGURE_DEPENDS src/study/*.c)
add_library(hscara_study STATIC ${HS_STUDY_SRC})
target_compile_options(hscara_study PRIVATE ${HS_WARN})
target_include_directories(hscara_study PRIVATE ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(hscara_study PUBLIC ${HS_IO_LIB} hscara_core PkgConfig::SQLITE3
                      PkgConfig::NLOPT PkgConfig::FYAML PkgConfig::PLPLOT)
target_compile_definitions(hscara_study PRIVATE HS_VERSION="${PROJECT_VERSION}")
if(HS_HAVE_MPI)
  target_compile_definitions(hscara_study PUBLIC HSCARA_HAVE_MPI=1)
  target_link_libraries(hscara_study PUBLIC MPI::MPI_C)
endif()
if(TARGET hscara)
  target_link_libraries(hscara PRIVATE hscara_study)
endif()
foreach(src ${HS_TEST_SRC} ${HS_BENCH_SRC})
  get_filename_component(name ${src} NAME_WE)
  if(TARGET ${name})
    target_link_libraries(${name} PRIVATE hscara_study)
  endif()
endforeach()
if(HS_HAVE_MPI AND NOT HSCARA_SANITIZE AND TEST test_study_sweep)
  set_property(TEST test_study_sweep APPEND PROPERTY ENVIRONMENT
               "HSCARA_MPIRUN=${MPIEXEC_EXECUTABLE}")
endif()
# ==== end of the studies block ====
