# Test of cmake/check_layers.cmake: on a tree of its own, an upward include, a private header of another layer and
# an unknown layer each fail the check (naming the file and the include); the same tree without them passes.
#   cmake -DCHECK=<cmake/check_layers.cmake> -DWORK=<scratch dir> -P tests/layers/check_layers_test.cmake
cmake_minimum_required(VERSION 3.25)
set(layers "core;model;control;sim;runtime")
file(REMOVE_RECURSE "${WORK}")
file(WRITE "${WORK}/include/softankle/core/types.hpp" "#pragma once\n")
file(WRITE "${WORK}/include/softankle/model/kinematics.hpp" "#pragma once\n#include \"softankle/core/types.hpp\"\n")
file(WRITE "${WORK}/include/softankle/runtime/loop.hpp" "#pragma once\n#include \"softankle/model/kinematics.hpp\"\n")
file(WRITE "${WORK}/src/runtime/clock.hpp" "#pragma once\n")
file(WRITE "${WORK}/src/runtime/loop.cpp" "#include \"clock.hpp\"\n#include \"softankle/runtime/loop.hpp\"\n")

function(check expect_ok needle)
  execute_process(COMMAND ${CMAKE_COMMAND} -DROOT=${WORK} "-DLAYERS=${layers}" -P ${CHECK}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(expect_ok AND NOT rc EQUAL 0)
    message(FATAL_ERROR "a clean tree failed the check:\n${err}")
  endif()
  if(NOT expect_ok)
    if(rc EQUAL 0)
      message(FATAL_ERROR "the check passed a tree with: ${needle}")
    endif()
    string(FIND "${err}" "${needle}" at)
    if(at EQUAL -1)
      message(FATAL_ERROR "the check failed without naming '${needle}':\n${err}")
    endif()
  endif()
endfunction()

check(TRUE "")
# model may not include runtime
file(WRITE "${WORK}/src/model/kinematics.cpp" "#include \"softankle/runtime/loop.hpp\"\n")
check(FALSE "src/model/kinematics.cpp: #include \"softankle/runtime/loop.hpp\": model may not include runtime")
file(REMOVE "${WORK}/src/model/kinematics.cpp")
# a header of a lower layer including a higher one
file(WRITE "${WORK}/include/softankle/core/types.hpp" "#pragma once\n#include \"softankle/sim/plant.hpp\"\n")
check(FALSE "include/softankle/core/types.hpp: #include \"softankle/sim/plant.hpp\": core may not include sim")
file(WRITE "${WORK}/include/softankle/core/types.hpp" "#pragma once\n")
# another layer's private header by relative path
file(WRITE "${WORK}/src/sim/plant.cpp" "#include \"../runtime/clock.hpp\"\n")
check(FALSE "src/sim/plant.cpp: #include \"../runtime/clock.hpp\": a private header of another layer")
file(REMOVE "${WORK}/src/sim/plant.cpp")
# not a layer
file(WRITE "${WORK}/src/sim/plant.cpp" "#include \"softankle/console/server.hpp\"\n")
check(FALSE "'console' is not a layer")
file(REMOVE "${WORK}/src/sim/plant.cpp")
check(TRUE "")
file(REMOVE_RECURSE "${WORK}")
message(STATUS "check_layers: 4 kinds of violation caught, the clean tree passes")
