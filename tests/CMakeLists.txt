# Test layout:
#   unit/test_*.cpp          serial GoogleTest programs (PETSc initialised, 1 rank)
#   mpi/test_*.cpp           GoogleTest programs run at 1, 2 and 3 ranks
#   regression/*.cmake       driver runs checked by scripts
#   errors/                  bad-input cases: message and non-zero exit
set(MPIEXEC_ENV "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1;OMPI_MCA_btl_vader_single_copy_mechanism=none")
set(PDSHRINK_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with numpy and h5py (Debian's)")

add_library(pdshrink_gtest_main STATIC common/gtest_petsc_main.cpp)
target_link_libraries(pdshrink_gtest_main PUBLIC pdshrink_core GTest::gtest)
target_include_directories(pdshrink_gtest_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)

file(GLOB UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.cpp)
foreach(src ${UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  # The core's flags: header kernels (kernels_*.h) are tested in the form the binary runs them.
  target_compile_options(${name} PRIVATE -Wall -Wextra ${PDSHRINK_FAST})
  target_link_libraries(${name} PRIVATE pdshrink_gtest_main)
  add_test(NAME unit.${name} COMMAND ${name})
  set_tests_properties(unit.${name} PROPERTIES ENVIRONMENT "${MPIEXEC_ENV}" LABELS unit)
endforeach()
# The ADR's vector passes once more in their portable form (no -march: no AVX-512 branch).
add_executable(test_adr_rules_portable ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_adr_rules.cpp)
target_compile_options(test_adr_rules_portable PRIVATE -Wall -Wextra -fno-math-errno -mno-avx512f)
target_link_libraries(test_adr_rules_portable PRIVATE pdshrink_gtest_main)
add_test(NAME unit.test_adr_rules_portable COMMAND test_adr_rules_portable)
set_tests_properties(unit.test_adr_rules_portable PROPERTIES ENVIRONMENT "${MPIEXEC_ENV}" LABELS unit)

file(GLOB MPI_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mpi/test_*.cpp)
foreach(src ${MPI_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  target_link_libraries(${name} PRIVATE pdshrink_gtest_main)
  foreach(np 1 2 3)
    add_test(NAME mpi.${name}.np${np} COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${np} ${MPIEXEC_PREFLAGS} $<TARGET_FILE:${name}>)
    set_tests_properties(mpi.${name}.np${np} PROPERTIES ENVIRONMENT "${MPIEXEC_ENV}" PROCESSORS ${np} LABELS mpi)
  endforeach()
endforeach()

file(GLOB REGRESSION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regression/*.cmake)
foreach(script ${REGRESSION_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME regression.${name}
           COMMAND ${CMAKE_COMMAND} -DPDSHRINK=$<TARGET_FILE:pdshrink> -DMPIEXEC=${MPIEXEC_EXECUTABLE}
                   -DPYTHON=${PDSHRINK_PYTHON} -DSRC=${CMAKE_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/regression/${name}
                   -P ${script})
  set_tests_properties(regression.${name} PROPERTIES ENVIRONMENT "${MPIEXEC_ENV}" LABELS regression)
endforeach()

file(GLOB REGRESSION_SCRIPTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regression/*.sh)
foreach(script ${REGRESSION_SCRIPTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME regression.${name}
           COMMAND bash ${script} $<TARGET_FILE:pdshrink> ${MPIEXEC_EXECUTABLE} ${PDSHRINK_PYTHON} ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/regression/${name})
  set_tests_properties(regression.${name} PROPERTIES ENVIRONMENT "${MPIEXEC_ENV}" LABELS regression PROCESSORS 2 TIMEOUT 600)
endforeach()

add_subdirectory(errors)

# Needs ParaView (pvbatch) and xvfb-run: exit 77 (no pvbatch) is a skip, with its message.
if(TEST regression.paraview_readers)
  set_tests_properties(regression.paraview_readers PROPERTIES SKIP_RETURN_CODE 77)
endif()
if(TEST regression.output_full_disk)
  set_tests_properties(regression.output_full_disk PROPERTIES SKIP_RETURN_CODE 77)
endif()
# The study tools run their tiny study on 1 rank (about 35 s on a shared machine).
if(TEST regression.study_tools)
  set_tests_properties(regression.study_tools PROPERTIES PROCESSORS 1 TIMEOUT 300)
endif()
