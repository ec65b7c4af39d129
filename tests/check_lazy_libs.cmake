# The tool loads SQLite, PLplot, libmatio, LAPACKE, libzip and MPI on first use
# (src/io/*_lazy.c, src/sim/lapacke_lazy.c, src/fmu/zip_lazy.c, hscara_mpi.so): none of
# them may be among the shared libraries it needs at start (its DT_NEEDED entries), or
# every hscara process, `hscara list` included, loads and relocates it.
#   cmake -DREADELF=readelf -DTOOL=path/to/hscara -P check_lazy_libs.cmake
execute_process(COMMAND ${READELF} -d ${TOOL} OUTPUT_VARIABLE out ERROR_VARIABLE errout
                RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "check_lazy_libs: ${READELF} -d ${TOOL} failed: ${errout}")
endif()
if(NOT out MATCHES "NEEDED")
  message(FATAL_ERROR "check_lazy_libs: ${TOOL} has no NEEDED entries: not a dynamic executable?")
endif()
set(bad "")
foreach(lib sqlite3 plplot matio lapacke zip mpi)
  if(out MATCHES "\\(NEEDED\\)[^\n]*\\[lib${lib}[-.]")
    list(APPEND bad "lib${lib}")
  endif()
endforeach()
if(bad)
  message(FATAL_ERROR "check_lazy_libs: ${TOOL} needs ${bad} at start; they are loaded on first "
                      "use: include the *_lazy.h header instead of the library's own")
endif()
message(STATUS "check_lazy_libs: none of the libraries loaded on first use is linked at start")
