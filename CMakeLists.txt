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

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)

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

file(GLOB_RECURSE SOFTANKLE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
add_library(softankle STATIC ${SOFTANKLE_SOURCES})
add_library(softankle::softankle ALIAS softankle)
target_include_directories(softankle PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(softankle PUBLIC Eigen3::Eigen Threads::Threads
                      PRIVATE yaml-cpp fmt::fmt nlohmann_json::nlohmann_json $<BUILD_INTERFACE:softankle_warnings>)
target_compile_definitions(softankle PUBLIC EIGEN_MPL2_ONLY
                           PRIVATE SOFTANKLE_VERSION="${PROJECT_VERSION}"
                                   SOFTANKLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(softankle PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME softankle)

if(SOFTANKLE_BUILD_APPS)
  find_package(CLI11 REQUIRED)
  file(GLOB SOFTANKLE_APP_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/apps/*.cpp)
  add_executable(softankle_cli ${SOFTANKLE_APP_SOURCES})
  set_target_properties(softankle_cli PROPERTIES OUTPUT_NAME softankle)
  target_link_libraries(softankle_cli PRIVATE softankle CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json softankle_warnings)
  install(TARGETS softankle_cli RUNTIME DESTINATION bin)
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
install(TARGETS softankle EXPORT softankleTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/softankle DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY config scenarios DESTINATION ${CMAKE_INSTALL_DATADIR}/softankle)
install(EXPORT softankleTargets NAMESPACE softankle:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/softankle)
configure_package_config_file(cmake/softankleConfig.cmake.in ${PROJECT_BINARY_DIR}/softankleConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/softankle)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/softankleConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/softankleConfig.cmake ${PROJECT_BINARY_DIR}/softankleConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/softankle)
