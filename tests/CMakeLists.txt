find_package(GTest REQUIRED)
file(GLOB_RECURSE SOFTANKLE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
# The test files whose tests start threads: the loop with its log writer, the status line of a run, the UDP box and
# client, the experiments' worker pool. The tsan preset (scripts/test.sh --tsan) builds the test binary from these
# alone and runs them under ThreadSanitizer; a new test file that starts threads joins this list.
set(SOFTANKLE_THREADED_TEST_SOURCES
    runtime/lifecycle_test.cpp
    runtime/log_ring_test.cpp
    runtime/loop_test.cpp
    experiment/run_test.cpp
    runtime/sim_backend_test.cpp
    runtime/udp_test.cpp
    experiment/reproduce_test.cpp
    session/session_test.cpp
    console/console_test.cpp
    experiment/study_test.cpp
    experiment/identify_test.cpp)
if(SOFTANKLE_TSAN)
  list(TRANSFORM SOFTANKLE_THREADED_TEST_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
  set(SOFTANKLE_TEST_SOURCES ${SOFTANKLE_THREADED_TEST_SOURCES})
endif()
add_executable(softankle_tests ${SOFTANKLE_TEST_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/support/alloc_counter.cpp)
target_include_directories(softankle_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(softankle_tests PRIVATE softankle GTest::gtest GTest::gtest_main GTest::gmock
                      nlohmann_json::nlohmann_json yaml-cpp fmt::fmt softankle_warnings PkgConfig::HTTPLIB)
target_compile_definitions(softankle_tests PRIVATE SOFTANKLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           SOFTANKLE_CLI="$<$<TARGET_EXISTS:softankle_cli>:$<TARGET_FILE:softankle_cli>>")
if(TARGET softankle_cli)
  add_dependencies(softankle_tests softankle_cli)
endif()
include(GoogleTest)
# The tests that run a loop in real time against a box (serve-sim over udp, with the comm watchdog at 20 ms) hold one
# lock, so that ctest -j never runs two of them at once on a small machine: two real-time client-and-box pairs on two
# cores once starved one session past its watchdog in CI (21 stale frames). They still run beside other tests.
set(SOFTANKLE_REALTIME_TESTS
    "SessionCli.*OverUdp:SessionCli.ASessionKilledMidway*:SessionControl.*:UdpRealTime.*:ServeSimCommand.*:RunCommand.*")
# Under ThreadSanitizer the loop runs several times slower on the wall clock, without a real-time priority: the
# console tests whose assertions need a session to keep its 1 kHz for seconds (no comm-watchdog stop) run in the
# release and ASan passes only (the TSan pass once saw one aborted by the watchdog); the other console tests, which
# exercise the same threads, stay in it.
# The identification's recovery over ten seeds (about 30 s of single-threaded fitting in the release build) runs in
# the release pass only: the sanitizer passes run the same fit and predictor in the other Identify tests; its
# command-line run and the single-threaded flagging are left out of TSan too (the threaded fit, one thread against
# two, stays in the pass).
# Under ASan these take minutes (the plant's arithmetic at -O1 with checks: 83 s for the calibration's 10 robots);
# the release pass runs them, and the sanitizer passes run the rest of their files.
set(SOFTANKLE_SANITIZER_SLOW_TESTS
    "Identify.RecoversTheSimulatedRobotsValvesOverTenSeeds:Calibrate.KeepsTheClosestFinishedRobotsAndTheSampleReproducesThem:IdentifyPlatform.RecoversTheSimulatedPlatformOverTenSeeds:IdentifyPlatform.TheForceLawsAreComparedByAic")
set(SOFTANKLE_TSAN_SLOW_TESTS
    "Console.ASessionWhosePageNeverComesBackIsStopped:Console.ALostPage*:${SOFTANKLE_SANITIZER_SLOW_TESTS}:Identify.TheFilesLoad*:Identify.WhatTheLogs*")
set(unfiltered "-${SOFTANKLE_REALTIME_TESTS}")
if(SOFTANKLE_TSAN)
  set(unfiltered "-${SOFTANKLE_REALTIME_TESTS}:${SOFTANKLE_TSAN_SLOW_TESTS}")
elseif(SOFTANKLE_SANITIZE)
  set(unfiltered "-${SOFTANKLE_REALTIME_TESTS}:${SOFTANKLE_SANITIZER_SLOW_TESTS}")
endif()
gtest_discover_tests(softankle_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "${unfiltered}"
                     PROPERTIES TIMEOUT 600)
# They also run alone (RUN_SERIAL): beside the browser's and Python's tests (Chromium starting its processes) a loop
# period of a real-time session twice took 100 ms in CI (loop-overrun), on both attempts of a run.
gtest_discover_tests(softankle_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "${SOFTANKLE_REALTIME_TESTS}"
                     PROPERTIES TIMEOUT 600 RESOURCE_LOCK realtime RUN_SERIAL TRUE)

# The layer order (cmake/check_layers.cmake): the tree holds it, and the check catches what breaks it.
add_test(NAME LayerCheck.TheTreeHoldsTheLayerOrder
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} "-DLAYERS=${SOFTANKLE_LAYERS}"
                 -P ${PROJECT_SOURCE_DIR}/cmake/check_layers.cmake)
add_test(NAME LayerCheck.CatchesUpwardAndPrivateIncludes
         COMMAND ${CMAKE_COMMAND} -DCHECK=${PROJECT_SOURCE_DIR}/cmake/check_layers.cmake
                 -DWORK=${CMAKE_CURRENT_BINARY_DIR}/layer-check-tree
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers_test.cmake)

# The fault table of docs/safety.md is generated (softankle faults --markdown, scripts/update-fault-table.sh): the
# check runs the whole matrix and fails when the text between the markers differs from what it prints.
if(TARGET softankle_cli)
  add_test(NAME FaultTable.TheDocsTableIsTheBuilds
           COMMAND ${CMAKE_COMMAND} -DSOFTANKLE=$<TARGET_FILE:softankle_cli> -DDOC=${PROJECT_SOURCE_DIR}/docs/safety.md
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/fault-table-check
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/runtime/fault_table_check.cmake)
  set_tests_properties(FaultTable.TheDocsTableIsTheBuilds PROPERTIES TIMEOUT 600)
endif()

# The therapist's console in a real browser (tests/console/browser_test.py): headless Chromium and chromedriver from
# Debian, driven by Selenium under Debian's own interpreter (/usr/bin/python3, which has python3-selenium and
# python3-pytest; a python3 earlier on PATH may not). It fails, never skips, when the browser cannot start.
if(TARGET softankle_cli)
  add_test(NAME ConsoleBrowser.AddAssessRunEstopReloadAndKill
           COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/console/browser_test.py)
  set_tests_properties(ConsoleBrowser.AddAssessRunEstopReloadAndKill PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE
    ENVIRONMENT "SOFTANKLE=$<TARGET_FILE:softankle_cli>;SOFTANKLE_SHOTS=${CMAKE_CURRENT_BINARY_DIR}/console-shots")
endif()

# The Python package (tests/python, docs/python.md) under Debian's interpreter, the build's package on PYTHONPATH:
# against the command line (the same figures for the same inputs), against physics, its errors, the GIL, and the
# examples run to the end.
if(TARGET softankle_cli AND TARGET softankle_python)
  add_test(NAME Python.PackageAgainstTheCommandLineAndPhysics
           COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(Python.PackageAgainstTheCommandLineAndPhysics PROPERTIES TIMEOUT 600
    ENVIRONMENT "SOFTANKLE=$<TARGET_FILE:softankle_cli>;PYTHONPATH=${PROJECT_BINARY_DIR}/python;MPLBACKEND=Agg")
endif()

# Studies on a real Slurm (scripts/slurm-test.sh, docs/studies.md): a one-node cluster started for the test from
# Debian's slurm-wlm and munge, a 64-task study as a job array against the same study run locally, byte for byte, a
# lost array task resubmitted, a small calibration as a job array against the same calibration run locally, and the
# reproduction over its sample (reproduce --uncertainty) as a job array against the same reproduction run locally. It
# fails, never skips, when Slurm cannot be started. Not in the sanitizer passes (the
# daemons are not this project's code, and the same study engine runs there in Study.*).
if(TARGET softankle_cli AND NOT SOFTANKLE_SANITIZE)
  add_test(NAME Slurm.AStudyACalibrationAndAReproductionAsJobArraysAreTheLocalRuns
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/slurm-test.sh $<TARGET_FILE:softankle_cli>
                   ${CMAKE_CURRENT_SOURCE_DIR}/studies/slurm-64.yaml ${CMAKE_CURRENT_BINARY_DIR}/slurm-check)
  set_tests_properties(Slurm.AStudyACalibrationAndAReproductionAsJobArraysAreTheLocalRuns PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
endif()
