# The fault table of docs/safety.md is the build's: the text between its markers must be what
# `softankle faults --markdown` prints now (scripts/update-fault-table.sh rewrites it).
#   cmake -DSOFTANKLE=<softankle> -DDOC=<docs/safety.md> -DWORK=<scratch dir> -P tests/runtime/fault_table_check.cmake
cmake_minimum_required(VERSION 3.25)
set(begin_marker "<!-- fault-table:begin -->")
set(end_marker "<!-- fault-table:end -->")
set(regenerate "regenerate it with scripts/update-fault-table.sh ${SOFTANKLE} (and commit docs/safety.md)")

execute_process(COMMAND ${SOFTANKLE} faults --markdown --quiet
                RESULT_VARIABLE rc OUTPUT_VARIABLE table ERROR_VARIABLE err)
# Exit 1 means a scenario failed: the table says so (FAIL), and the text decides.
if(NOT (rc EQUAL 0 OR rc EQUAL 1))
  message(FATAL_ERROR "softankle faults --markdown failed (exit ${rc}):\n${err}")
endif()

file(READ "${DOC}" doc)
string(FIND "${doc}" "${begin_marker}" b)
string(FIND "${doc}" "${end_marker}" e)
if(b EQUAL -1 OR e EQUAL -1 OR e LESS b)
  message(FATAL_ERROR "${DOC} has no '${begin_marker}' ... '${end_marker}' block; add the two markers on lines of "
                      "their own where the fault table goes, then ${regenerate}")
endif()
string(LENGTH "${begin_marker}" n)
math(EXPR start "${b} + ${n}")
math(EXPR len "${e} - ${start}")
string(SUBSTRING "${doc}" ${start} ${len} block)

if(NOT block STREQUAL "\n${table}")
  file(MAKE_DIRECTORY "${WORK}")
  file(WRITE "${WORK}/doc-table.md" "${block}")
  file(WRITE "${WORK}/built-table.md" "\n${table}")
  set(diff_text "")
  find_program(DIFF diff)
  if(DIFF)
    execute_process(COMMAND ${DIFF} -u "${WORK}/doc-table.md" "${WORK}/built-table.md" OUTPUT_VARIABLE diff_text)
  endif()
  message(FATAL_ERROR "the fault table in ${DOC} differs from what `softankle faults --markdown` prints "
                      "(${WORK}/doc-table.md against ${WORK}/built-table.md):\n${diff_text}\n"
                      "The table is generated: do not edit it by hand; ${regenerate}.")
endif()
