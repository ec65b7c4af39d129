# The physics and control layers include only what is below them (docs/api.md, "Layers"):
#   0 util     common version
#   1 plant    fluid valve actuator column arm supply plant analysis
#   2 sense    sense
#   3 traj     traj plan shaper timetable
#   4 control  control motion damping dob cascade
#   5 sim      sim (the integrators)
#   6 loop     loop (the closed loop, assembled once)
# A public header of a layer includes headers of its own layer or below; a source file in
# src/plant, src/sense, src/traj, src/control or src/loop includes headers of its directory's
# layer or below. So the trajectory (planner, shapers) never calls the controllers, the
# controllers never the loop, and the loop never the experiment above it.
#   cmake -DSOURCE_DIR=<project> -P check_layers.cmake
set(layer_util common version)
set(layer_plant fluid valve actuator column arm supply plant analysis)
set(layer_sense sense)
set(layer_traj traj plan shaper timetable)
set(layer_control control motion damping dob ilc rls cascade)
set(layer_sim sim)
set(layer_loop loop)
set(layers util plant sense traj control sim loop)
set(rank 0)
foreach(l IN LISTS layers)
  foreach(h IN LISTS layer_${l})
    set(rank_of_${h} ${rank})
  endforeach()
  set(rank_of_layer_${l} ${rank})
  math(EXPR rank "${rank} + 1")
endforeach()
set(bad "")
# what a file may include: headers ranked at or below its own rank (unranked headers,
# e.g. experiment.h or io.h, are above every layer checked here)
function(check_file path own_rank)
  file(STRINGS "${path}" incs REGEX "#include \"hscara/[a-z_0-9]+\\.h\"")
  foreach(line IN LISTS incs)
    string(REGEX REPLACE ".*#include \"hscara/([a-z_0-9]+)\\.h\".*" "\\1" h "${line}")
    if(NOT DEFINED rank_of_${h})
      set(bad "${bad}\n  ${path} includes hscara/${h}.h, above its layer" PARENT_SCOPE)
    elseif(rank_of_${h} GREATER own_rank)
      set(bad "${bad}\n  ${path} includes hscara/${h}.h (layer ${rank_of_${h}}), above its layer ${own_rank}" PARENT_SCOPE)
    endif()
  endforeach()
endfunction()
foreach(l IN LISTS layers)
  foreach(h IN LISTS layer_${l})
    if(EXISTS "${SOURCE_DIR}/include/hscara/${h}.h")
      check_file("${SOURCE_DIR}/include/hscara/${h}.h" ${rank_of_${h}})
    endif()
  endforeach()
endforeach()
foreach(d plant sense traj control loop)
  file(GLOB srcs "${SOURCE_DIR}/src/${d}/*.c" "${SOURCE_DIR}/src/${d}/*.h")
  foreach(f IN LISTS srcs)
    check_file("${f}" ${rank_of_layer_${d}})
  endforeach()
endforeach()
if(bad)
  message(FATAL_ERROR "layering broken:${bad}")
endif()
message(STATUS "layers: util < plant < sense < traj < control < sim < loop, every include downward")
