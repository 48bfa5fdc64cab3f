cmake_minimum_required(VERSION 3.25)
project(softankle VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Compliant ankle rehabilitation robot: model, simulated robot, controllers, experiments, runtime")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SOFTANKLE_WERROR "Treat warnings as errors" OFF)
option(SOFTANKLE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SOFTANKLE_BUILD_TESTS "Build the test suite" ON)
option(SOFTANKLE_BUILD_BENCH "Build the benchmarks" ON)
option(SOFTANKLE_BUILD_APPS "Build the softankle command line" ON)
option(SOFTANKLE_TSAN "Build with ThreadSanitizer" OFF)
option(SOFTANKLE_BUILD_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang; everything with ASan + UBSan)" OFF)
option(SOFTANKLE_BUILD_PYTHON "Build the Python module (import softankle; pybind11, Debian's python3)" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)
# libsodium (Debian: libsodium-dev) for the I/O link's HMAC-SHA256 and its random session ids (docs/protocol.md);
# it ships a pkg-config file, no CMake package.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium>=1.0.18)
# FFTW (Debian: libfftw3-dev) for the chattering index's spectra.
pkg_check_modules(FFTW REQUIRED IMPORTED_TARGET fftw3>=3.3)
# SQLiteCpp (Debian: libsqlitecpp-dev, over libsqlite3-dev) for the session layer's patient database (docs/sessions.md).
find_package(SQLiteCpp 3 REQUIRED)
# cpp-httplib (Debian: libcpp-httplib-dev) for the therapist's console (docs/console.md); a pkg-config file only.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib>=0.11)
# NLopt (Debian: libnlopt-cxx-dev) for `softankle tune` (docs/studies.md, "Tuning").
find_package(NLopt REQUIRED)
# Boost's header-only Random (Debian: libboost-dev) for a study's Sobol sample (boost/random/sobol.hpp).
find_package(Boost 1.71 REQUIRED)
# Ceres Solver (Debian: libceres-dev) for `softankle identify`'s nonlinear least squares (docs/identification.md).
find_package(Ceres 2 REQUIRED)

add_library(softankle_warnings INTERFACE)
target_compile_options(softankle_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wno-sign-conversion $<$<BOOL:${SOFTANKLE_WERROR}>:-Werror>)
# Nothing in the project reads errno after a math call or traps on floating-point exceptions; without them the
# compiler may inline sqrt, need not treat exp, log and friends as writing to memory, and may schedule and
# if-convert arithmetic freely (together about 6 % of a plant step, docs/performance.md). Results are unchanged:
# neither flag relaxes IEEE rounding, NaN or signed-zero semantics.
add_compile_options(-fno-math-errno -fno-trapping-math)
if(SOFTANKLE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SOFTANKLE_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(SOFTANKLE_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SOFTANKLE_BUILD_FUZZ needs clang (libFuzzer): cmake --preset fuzz")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- the library, one static library per layer (docs/architecture.md) ----------------------------------------
# Each layer links only the layers below it; cmake/check_layers.cmake fails the build when a file includes a header of
# a layer above its own (or another layer's private header), so the order cannot rot silently.
# The python layer (src/python: the module's bindings) is checked like the others and built as the module
# (python/CMakeLists.txt), not as a library.
set(SOFTANKLE_LAYERS core model control sim runtime config experiment session console python)
set(SOFTANKLE_LIBRARY_LAYERS ${SOFTANKLE_LAYERS})
list(REMOVE_ITEM SOFTANKLE_LIBRARY_LAYERS python)
set(previous "")
foreach(layer ${SOFTANKLE_LIBRARY_LAYERS})
  file(GLOB_RECURSE layer_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${layer}/*.cpp)
  add_library(softankle_${layer} STATIC ${layer_sources})
  add_library(softankle::${layer} ALIAS softankle_${layer})
  target_include_directories(softankle_${layer} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:include>)
  target_link_libraries(softankle_${layer} PRIVATE $<BUILD_INTERFACE:softankle_warnings>)
  if(previous)
    target_link_libraries(softankle_${layer} PUBLIC softankle_${previous})
  endif()
  target_compile_definitions(softankle_${layer} PRIVATE SOFTANKLE_VERSION="${PROJECT_VERSION}"
                                                         SOFTANKLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(softankle_${layer} PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME ${layer})
  set(previous ${layer})
endforeach()
target_link_libraries(softankle_core PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_definitions(softankle_core PUBLIC EIGEN_MPL2_ONLY)
target_link_libraries(softankle_control PRIVATE fmt::fmt)
target_link_libraries(softankle_runtime PRIVATE nlohmann_json::nlohmann_json fmt::fmt PkgConfig::SODIUM)
target_link_libraries(softankle_config PRIVATE yaml-cpp fmt::fmt)
target_link_libraries(softankle_experiment PRIVATE nlohmann_json::nlohmann_json fmt::fmt PkgConfig::FFTW SQLiteCpp
                                                   NLopt::nlopt Boost::headers Ceres::ceres)
target_link_libraries(softankle_session PRIVATE SQLiteCpp nlohmann_json::nlohmann_json fmt::fmt)
target_link_libraries(softankle_console PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json fmt::fmt)
# The whole library: softankle::softankle.
add_library(softankle INTERFACE)
add_library(softankle::softankle ALIAS softankle)
target_link_libraries(softankle INTERFACE softankle_console)
set_target_properties(softankle PROPERTIES EXPORT_NAME softankle)

# The layer check, part of every build (and a test, which also shows that it catches an upward include).
add_custom_target(softankle_layer_check ALL
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DLAYERS="${SOFTANKLE_LAYERS}"
          -P ${PROJECT_SOURCE_DIR}/cmake/check_layers.cmake
  COMMENT "Checking that every layer includes only the layers below it"
  VERBATIM)
foreach(layer ${SOFTANKLE_LIBRARY_LAYERS})
  add_dependencies(softankle_${layer} softankle_layer_check)
endforeach()

if(SOFTANKLE_BUILD_APPS)
  find_package(CLI11 REQUIRED)
  file(GLOB SOFTANKLE_APP_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/apps/*.cpp)
  add_executable(softankle_cli ${SOFTANKLE_APP_SOURCES})
  set_target_properties(softankle_cli PROPERTIES OUTPUT_NAME softankle)
  target_link_libraries(softankle_cli PRIVATE softankle CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json softankle_warnings)
  install(TARGETS softankle_cli RUNTIME DESTINATION bin)
endif()

if(SOFTANKLE_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(SOFTANKLE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SOFTANKLE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SOFTANKLE_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---- install + export: find_package(softankle) gives softankle::softankle
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
list(TRANSFORM SOFTANKLE_LIBRARY_LAYERS PREPEND softankle_ OUTPUT_VARIABLE SOFTANKLE_LAYER_TARGETS)
install(TARGETS softankle ${SOFTANKLE_LAYER_TARGETS} EXPORT softankleTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/softankle DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY config scenarios protocols studies DESTINATION ${CMAKE_INSTALL_DATADIR}/softankle)
# The console's pages, and uPlot from npm (scripts/install-deps.sh) beside them (docs/console.md).
install(DIRECTORY web/ DESTINATION ${CMAKE_INSTALL_DATADIR}/softankle/web
        PATTERN node_modules EXCLUDE PATTERN "package*.json" EXCLUDE PATTERN ".gitignore" EXCLUDE)
install(FILES web/node_modules/uplot/dist/uPlot.iife.min.js web/node_modules/uplot/dist/uPlot.min.css
        DESTINATION ${CMAKE_INSTALL_DATADIR}/softankle/web/vendor OPTIONAL)
install(EXPORT softankleTargets NAMESPACE softankle:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/softankle)
configure_package_config_file(cmake/softankleConfig.cmake.in ${PROJECT_BINARY_DIR}/softankleConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/softankle)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/softankleConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/softankleConfig.cmake ${PROJECT_BINARY_DIR}/softankleConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/softankle)
