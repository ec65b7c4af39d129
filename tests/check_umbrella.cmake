# Every public header in include/hscara is included by hscara.h (which the README and
# docs/api.md promise). cmake -DINCLUDE_DIR=include/hscara -P check_umbrella.cmake
file(READ "${INCLUDE_DIR}/hscara.h" umbrella)
file(GLOB headers RELATIVE "${INCLUDE_DIR}" "${INCLUDE_DIR}/*.h")
set(missing "")
foreach(h IN LISTS headers)
  if(NOT h STREQUAL "hscara.h" AND NOT umbrella MATCHES "#include \"hscara/${h}\"")
    list(APPEND missing ${h})
  endif()
endforeach()
# version.h is generated into the build tree; the umbrella must include it too
if(NOT umbrella MATCHES "#include \"hscara/version.h\"")
  list(APPEND missing version.h)
endif()
if(missing)
  message(FATAL_ERROR "include/hscara/hscara.h does not include: ${missing}")
endif()
list(LENGTH headers n)
message(STATUS "hscara.h includes all ${n} public headers")
