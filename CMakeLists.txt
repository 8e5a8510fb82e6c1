cmake_minimum_required(VERSION 3.18)
project(pdshrink LANGUAGES C CXX VERSION 0.1.0)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(MPI REQUIRED COMPONENTS C CXX)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PETSC REQUIRED IMPORTED_TARGET PETSc)
set(HDF5_PREFER_PARALLEL TRUE)
find_package(HDF5 REQUIRED COMPONENTS C)
if(NOT HDF5_IS_PARALLEL)
  message(FATAL_ERROR "pdshrink needs the parallel (MPI) build of HDF5 (Debian: libhdf5-openmpi-dev)")
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_path(METIS_INCLUDE_DIR metis.h REQUIRED)
find_library(METIS_LIBRARY metis REQUIRED)
find_package(GTest REQUIRED)

# PDSHRINK_NATIVE (default ON): compile the core and the tools for the build machine's CPU
# (-march=native). On a CPU with AVX-512 this turns on the AVX-512 force sweep
# (include/pdshrink/kernels_mech.h, #ifdef __AVX512F__); OFF builds the portable kernel only, for
# binaries that must run on other machines. Either way `-mech_kernel both_ends_portable` runs the
# portable kernel, and tests/mpi/test_mech_kernels.cpp checks both against a scalar reference.
option(PDSHRINK_NATIVE "Compile for the build machine's CPU (-march=native; AVX-512 force sweep where available)" ON)
# -fno-math-errno lets GCC vectorise sqrt in the bond kernels (see PERFORMANCE notes in README).
set(PDSHRINK_WARN -Wall -Wextra)
set(PDSHRINK_FAST -fno-math-errno)
if(PDSHRINK_NATIVE)
  list(APPEND PDSHRINK_FAST -march=native)
endif()
message(STATUS "pdshrink: PDSHRINK_NATIVE=${PDSHRINK_NATIVE} (core and tools compiled with: ${PDSHRINK_FAST})")

file(GLOB PDSHRINK_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.cpp)
# The convex-geometry code (GJK, SAT, densification) measured about 2x faster at -O2 than -O3.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/shapes.cpp ${CMAKE_SOURCE_DIR}/src/mesostructure.cpp PROPERTIES COMPILE_OPTIONS "-O2")
# The reproducible flow sums: no FMA contraction, so a vectorised loop body and its scalar tail
# (whose split depends on the local length, hence on the partition) round every term alike.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/flow_reproducible.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
add_library(pdshrink_core ${PDSHRINK_SOURCES})
# Version and git commit for the output files' attributes, refreshed at every build.
add_custom_target(pdshrink_version_header
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${CMAKE_BINARY_DIR}/generated/pdshrink_version.h -DVERSION=${PROJECT_VERSION} -P ${CMAKE_SOURCE_DIR}/tools/version.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/pdshrink_version.h)
add_dependencies(pdshrink_core pdshrink_version_header)
target_include_directories(pdshrink_core PRIVATE ${CMAKE_BINARY_DIR}/generated)
target_include_directories(pdshrink_core PUBLIC ${CMAKE_SOURCE_DIR}/include ${METIS_INCLUDE_DIR})
target_compile_options(pdshrink_core PRIVATE ${PDSHRINK_WARN} ${PDSHRINK_FAST})
target_link_libraries(pdshrink_core PUBLIC PkgConfig::PETSC MPI::MPI_CXX ${HDF5_C_LIBRARIES} Eigen3::Eigen ${METIS_LIBRARY})
target_include_directories(pdshrink_core SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})

add_executable(pdshrink drivers/pdshrink.cpp)
target_compile_options(pdshrink PRIVATE ${PDSHRINK_WARN})
target_link_libraries(pdshrink PRIVATE pdshrink_core)

file(GLOB PDSHRINK_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cpp)
foreach(src ${PDSHRINK_TOOL_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE ${PDSHRINK_WARN} ${PDSHRINK_FAST})
  target_link_libraries(${name} PRIVATE pdshrink_core)
endforeach()

enable_testing()
add_subdirectory(tests)
