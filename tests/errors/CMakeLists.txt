# Bad input: each case must print one clear line naming the problem and exit non-zero, on any
# number of ranks, without deadlock (TIMEOUT catches a hang).
set(ERR_DIR ${CMAKE_CURRENT_BINARY_DIR})
function(pdshrink_error_case name np regex)
  add_test(NAME errors.${name}.np${np}
           COMMAND ${CMAKE_COMMAND} -DPDSHRINK=$<TARGET_FILE:pdshrink> -DMPIEXEC=${MPIEXEC_EXECUTABLE} -DNP=${np}
                   "-DARGS=${ARGN}" "-DREGEX=${regex}" -DWORK=${ERR_DIR}/${name}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check_error.cmake)
  set_tests_properties(errors.${name}.np${np} PROPERTIES ENVIRONMENT "${MPIEXEC_ENV}" TIMEOUT 60 LABELS errors PROCESSORS ${np})
endfunction()

foreach(np 1 2 3)
  pdshrink_error_case(dx_zero ${np} "-geom_dx must be > 0 mm, got 0" -geom_dx 0)
  pdshrink_error_case(misspelled ${np} "unknown option -geom_dxx" -geom_dxx 0.3)
endforeach()
pdshrink_error_case(dx_negative 2 "-geom_dx must be > 0 mm, got -0.1" -geom_dx -0.1)
pdshrink_error_case(horizon_below_dx 2 "-geom_m .*must lie in \\[1, 10\\], got 0.5" -geom_m 0.5)
pdshrink_error_case(specimen_below_horizon 2 "must exceed twice the horizon" -geom_diameter 1.0)
pdshrink_error_case(box_below_horizon 3 "box .* must exceed twice the horizon" -geom_type box -geom_lx 0.5 -geom_ly 4 -geom_lz 4)
pdshrink_error_case(unknown_enum 2 "Unknown option sphere for -geom_type" -geom_type sphere)
pdshrink_error_case(unknown_face 2 "Unknown enum value 'sides' for -geom_dry_faces" -geom_dry_faces sides)
pdshrink_error_case(box_face_on_cylinder 2 "-geom_dry_faces xmin applies to a box only" -geom_dry_faces xmin)
pdshrink_error_case(unwritable_out 2 "-out_dir '/proc/pdshrink' cannot be created or written" -out_dir /proc/pdshrink)
pdshrink_error_case(missing_options_file 2 "-options_file '/nonexistent/scene.opts' cannot be read" -options_file /nonexistent/scene.opts)
pdshrink_error_case(shell_too_thin 3 "-geom_shell_layers 2 is too thin" -geom_dx 0.5 -geom_shell_layers 2 -meso_none)
pdshrink_error_case(too_many_layers 2 "-geom_shell_layers must lie in \\[0, 20\\], got 50" -geom_shell_layers 50)
pdshrink_error_case(bad_paste_E 2 "-paste_E must be > 0, got -5" -paste_E -5)
pdshrink_error_case(bad_biot 2 "-paste_biot must lie in" -paste_biot 0.2)
pdshrink_error_case(bad_part_block 2 "-part_block must lie in \\[1, 16\\], got 0" -part_block 0)
