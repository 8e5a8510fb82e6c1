# The meso-structure (particle table and phase field) is bitwise the same on 1 and 3 ranks, and a
# YAML options file works like the command line. The stored vertices are each octahedron's: 6 per
# particle, all at the circumradius a = (pi d^3 / 8)^(1/3) of a regular octahedron of the volume
# of a d = 3 mm sphere (V = 4 a^3 / 3), and scipy's hull of them has the stored volume and pi d^3 / 6
# (relative 1e-9: the vertices are rotated and scaled in double, round-off ~1e-15).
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
for name in ('mesostructure/shape', 'mesostructure/center', 'mesostructure/rotation', 'mesostructure/scale', 'mesostructure/vertices', 'mesostructure/vertex_offset', 'lattice/phase', 'lattice/particle_id'):
    x, y = a[name][...], b[name][...]
    assert x.shape == y.shape and x.tobytes() == y.tobytes(), name + ' differs between 1 and 3 ranks'
from scipy.spatial import ConvexHull
m = a['mesostructure']
v, off, c, vol = m['vertices'][...], m['vertex_offset'][...], m['center'][...], m['volume'][...]
n = len(c)
assert off.shape == (n + 1,) and off[0] == 0 and off[-1] == len(v) and np.all(np.diff(off) == 6), 'not 6 vertices per octahedron'
a_ref, v_ref = (np.pi * 27 / 8) ** (1 / 3), np.pi * 27 / 6
for i in range(n):
    p = v[off[i]:off[i + 1]]
    r = np.linalg.norm(p - c[i], axis=1)
    assert np.all(np.abs(r / a_ref - 1) < 1e-9), f'particle {i}: vertex distances {r}, expected {a_ref}'
    h = ConvexHull(p).volume
    assert abs(h / vol[i] - 1) < 1e-9 and abs(h / v_ref - 1) < 1e-9, f'particle {i}: hull volume {h}, stored {vol[i]}, expected {v_ref}'
print('vertices: 6 per particle at the circumradius', a_ref, 'mm, hull volume', v_ref, 'mm^3')
print('meso-structure bitwise identical on 1 and 3 ranks:', a['mesostructure/shape'].shape[0], 'particles')
" ${WORK}/np1/pdshrink.h5 ${WORK}/np3/pdshrink.h5 RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "meso-structure differs between rank counts")
endif()
