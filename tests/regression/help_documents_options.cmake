# `pdshrink -help` documents every option with its unit and range (tests/regression/check_help.py).
execute_process(COMMAND ${PYTHON} ${SRC}/tests/regression/check_help.py ${PDSHRINK} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 120)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "-help check failed")
endif()
