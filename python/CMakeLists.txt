# The Python package softankle (docs/python.md): the compiled module _softankle (src/python, the python layer) in the
# package folder with its pure-Python part (python/softankle), in <build>/python/softankle, so that
#   PYTHONPATH=build/release/python /usr/bin/python3 -c "import softankle"
# works from the checkout; `cmake --install` puts the package where Debian's python3 finds it.
# Built against Debian's own interpreter (/usr/bin/python3, which has python3-numpy): a python3 earlier on PATH
# (pyenv, a virtual environment) may be another Python without numpy, whose module could not be imported by it.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "the Python the module is built for")
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG REQUIRED)

set(SOFTANKLE_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/softankle)
file(GLOB SOFTANKLE_PYTHON_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/python/*.cpp)
pybind11_add_module(softankle_python MODULE NO_EXTRAS ${SOFTANKLE_PYTHON_SOURCES})
set_target_properties(softankle_python PROPERTIES OUTPUT_NAME _softankle LIBRARY_OUTPUT_DIRECTORY ${SOFTANKLE_PYTHON_DIR})
target_link_libraries(softankle_python PRIVATE softankle nlohmann_json::nlohmann_json fmt::fmt softankle_warnings)
add_dependencies(softankle_python softankle_layer_check)

# The pure-Python files, copied beside the module on every build.
file(GLOB SOFTANKLE_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/softankle/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/softankle/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/softankle/py.typed)
set(copied "")
foreach(f ${SOFTANKLE_PYTHON_FILES})
  get_filename_component(name ${f} NAME)
  add_custom_command(OUTPUT ${SOFTANKLE_PYTHON_DIR}/${name} COMMAND ${CMAKE_COMMAND} -E copy ${f} ${SOFTANKLE_PYTHON_DIR}/${name}
                     DEPENDS ${f} VERBATIM)
  list(APPEND copied ${SOFTANKLE_PYTHON_DIR}/${name})
endforeach()
add_custom_target(softankle_python_files ALL DEPENDS ${copied})
add_dependencies(softankle_python softankle_python_files)

set(SOFTANKLE_PYTHON_INSTALL_DIR
    lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages/softankle
    CACHE PATH "where cmake --install puts the package (on Debian's python3 path under /usr/local and /usr)")
install(TARGETS softankle_python LIBRARY DESTINATION ${SOFTANKLE_PYTHON_INSTALL_DIR})
install(FILES ${SOFTANKLE_PYTHON_FILES} DESTINATION ${SOFTANKLE_PYTHON_INSTALL_DIR})
