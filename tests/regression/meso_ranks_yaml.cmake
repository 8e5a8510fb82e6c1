# The meso-structure (particle table and phase field) is bitwise the same on 1 and 3 ranks, and a
# YAML options file works like the command line.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
file(WRITE ${WORK}/scene.yaml "run_mode: meso\ngeom_diameter: 9\ngeom_height: 18\ngeom_dx: 0.4\nmeso_diameter: 3\nmeso_shape: octahedron\nmeso_seed: 4\nmeso_gap_particles: 0.1\nmeso_gap_surface: 0.1\n")
foreach(np 1 3)
  execute_process(COMMAND ${MPIEXEC} --oversubscribe -n ${np} ${PDSHRINK} -options_file_yaml ${WORK}/scene.yaml -out_dir ${WORK}/np${np}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 300)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "pdshrink -run_mode meso failed at ${np} ranks:\n${out}${err}")
  endif()
  if(NOT out MATCHES "octahedron +32 particles")
    message(FATAL_ERROR "the YAML options were not applied:\n${out}")
  endif()
endforeach()
execute_process(COMMAND ${PYTHON} -c "
import h5py, numpy as np, sys
a, b = (h5py.File(sys.argv[k], 'r') for k in (1, 2))
for name in ('mesostructure/shape', 'mesostructure/center', 'mesostructure/rotation', 'mesostructure/scale', 'lattice/phase', 'lattice/particle_id'):
    x, y = a[name][...], b[name][...]
    assert x.shape == y.shape and x.tobytes() == y.tobytes(), name + ' differs between 1 and 3 ranks'
print('meso-structure bitwise identical on 1 and 3 ranks:', a['mesostructure/shape'].shape[0], 'particles')
" ${WORK}/np1/pdshrink.h5 ${WORK}/np3/pdshrink.h5 RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "meso-structure differs between rank counts")
endif()
