# The HDF5 and XDMF files written at 1, 2 and 3 ranks, read back by an independent reader
# (h5py and an XML parser), are identical in natural order and match the lattice convention.
file(REMOVE_RECURSE ${WORK})
foreach(np 1 2 3)
  execute_process(COMMAND ${MPIEXEC} -n ${np} ${PDSHRINK} -run_mode lattice -geom_diameter 9 -geom_height 18 -geom_dx 0.5 -out_dir ${WORK}/np${np}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 120)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "pdshrink failed at ${np} ranks:\n${out}${err}")
  endif()
endforeach()
execute_process(COMMAND ${PYTHON} ${SRC}/tests/regression/check_output.py --dx 0.5 ${WORK}/np1 ${WORK}/np2 ${WORK}/np3
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "output check failed")
endif()
