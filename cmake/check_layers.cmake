# The layer check (docs/architecture.md): every file of a layer includes only the public headers of its own layer and
# of the layers below it, and a layer's private headers (src/<layer>/*.hpp) only from that layer's own sources.
#   cmake -DROOT=<source dir> -DLAYERS="core;model;..." -P cmake/check_layers.cmake
# Exits with an error listing every upward include (file:line: the include, the layers involved). Run by every
# build (the softankle_layer_check target) and by a test, which also shows that it catches an upward include.
cmake_minimum_required(VERSION 3.25)
if(NOT DEFINED ROOT OR NOT DEFINED LAYERS)
  message(FATAL_ERROR "check_layers: give -DROOT=<source dir> -DLAYERS=\"core;model;...\"")
endif()
string(REPLACE " " ";" LAYERS "${LAYERS}")

set(problems "")
set(rank 0)
foreach(layer ${LAYERS})
  set(rank_${layer} ${rank})
  math(EXPR rank "${rank} + 1")
endforeach()

foreach(layer ${LAYERS})
  file(GLOB_RECURSE files "${ROOT}/include/softankle/${layer}/*.hpp" "${ROOT}/src/${layer}/*.hpp"
       "${ROOT}/src/${layer}/*.cpp")
  foreach(f ${files})
    file(STRINGS "${f}" lines REGEX "^[ \t]*#[ \t]*include[ \t]*\"")
    file(RELATIVE_PATH rel "${ROOT}" "${f}")
    foreach(line ${lines})
      string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]*\"([^\"]+)\".*" "\\1" inc "${line}")
      set(other "")
      if(inc MATCHES "^softankle/([a-z_]+)/")
        set(other "${CMAKE_MATCH_1}")
      elseif(inc MATCHES "^\\.\\./")
        # A relative include out of the file's own folder: another layer's private header.
        list(APPEND problems "${rel}: #include \"${inc}\": a private header of another layer")
        continue()
      endif()
      if(other STREQUAL "")
        continue()
      endif()
      if(NOT DEFINED rank_${other})
        list(APPEND problems "${rel}: #include \"${inc}\": '${other}' is not a layer (${LAYERS})")
      elseif(rank_${other} GREATER rank_${layer})
        list(APPEND problems "${rel}: #include \"${inc}\": ${layer} may not include ${other} (a layer above it)")
      endif()
    endforeach()
  endforeach()
endforeach()

if(problems)
  list(LENGTH problems n)
  list(JOIN problems "\n  " text)
  message(FATAL_ERROR "check_layers: ${n} include(s) against the layer order ${LAYERS}:\n  ${text}")
endif()
