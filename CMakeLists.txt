cmake_minimum_required(VERSION 3.18...3.31)
project(blendcore VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Structure-aware transfer of facial blendshapes")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# scikit-build-core sets SKBUILD (to "2"); it is not a boolean, so test DEFINED.
if(DEFINED SKBUILD)
  set(_blendcore_default_python ON)
  set(_blendcore_default_tests OFF)
else()
  set(_blendcore_default_python OFF)
  set(_blendcore_default_tests ON)
endif()
option(BLENDCORE_BUILD_PYTHON "Build the pybind11 module blendcore._core" ${_blendcore_default_python})
option(BLENDCORE_BUILD_TESTS "Build the C++ tests (GoogleTest, run with ctest)" ${_blendcore_default_tests})
option(BLENDCORE_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
option(BLENDCORE_WITH_METIS
       "METIS nested-dissection fill-reducing ordering for large meshes (needs libmetis-dev)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Debian's OpenMesh 9 config has no version file: no version here.
find_package(OpenMesh CONFIG REQUIRED)
if(BLENDCORE_WITH_METIS)
  list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
  find_package(METIS 5)  # cmake/FindMETIS.cmake
  if(NOT METIS_FOUND)
    message(FATAL_ERROR "METIS was not found (BLENDCORE_WITH_METIS is ON): install it "
                        "(Debian: apt-get install libmetis-dev; or point METIS_ROOT at its "
                        "prefix) or configure with -DBLENDCORE_WITH_METIS=OFF (AMD ordering "
                        "only).")
  endif()
endif()

configure_file(cmake/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/blendcore/version.hpp @ONLY)

# ---- the C++ library -------------------------------------------------------------------
add_library(blendcore
  # io/: mesh files and input validation
  cpp/src/io/validation.cpp
  cpp/src/io/mesh_io.cpp
  cpp/src/io/mesh_file_check.cpp
  # utilities/: private building blocks (radix sort, threads, huge pages)
  cpp/src/utilities/radix_sort.cpp
  # linalg/: the cached factorization, its orderings and blocked solves
  cpp/src/linalg/cholesky_solver.cpp
  cpp/src/linalg/fill_ordering.cpp
  cpp/src/linalg/subtree_schedule.cpp
  cpp/src/linalg/triangular_solve.cpp
  # transfer/: the paper, Eq. 2-8
  cpp/src/transfer/cdf_table.cpp
  cpp/src/transfer/gradient_operator.cpp
  cpp/src/transfer/system_assembly.cpp
  cpp/src/transfer/structure_aware_transfer.cpp
  cpp/src/transfer/transfer_error.cpp
  # geometry/: what the methods are built from
  cpp/src/geometry/hat_gradients.cpp
  cpp/src/geometry/closest_point.cpp
  cpp/src/geometry/rbf_warp.cpp
  cpp/src/geometry/boundary_loops.cpp
  cpp/src/geometry/contact_detection.cpp
  cpp/src/geometry/contact_shapes.cpp
  cpp/src/geometry/coverage_falloff.cpp
  # methods/: the methods the paper compares with
  cpp/src/methods/deformation_system.cpp
  cpp/src/methods/correspondence_mapping.cpp
  cpp/src/methods/delta_transfer.cpp
  cpp/src/methods/deformation_transfer.cpp
  cpp/src/methods/contact_aware_transfer.cpp
  cpp/src/methods/expression_cloning.cpp
  cpp/src/methods/example_based_cloning.cpp
  # correspondence/: the automatic fit of a reference onto a source of any topology
  cpp/src/correspondence/correspondence.cpp
  cpp/src/correspondence/surface_matching.cpp
  cpp/src/correspondence/similarity_alignment.cpp
  cpp/src/correspondence/symmetry_plane.cpp
  cpp/src/correspondence/profile_start.cpp
  cpp/src/correspondence/deformation_graph.cpp
  cpp/src/correspondence/step_extrapolation.cpp
  cpp/src/correspondence/vertex_fit.cpp
  cpp/src/correspondence/coverage.cpp
  cpp/src/correspondence/canonical_pose.cpp
  cpp/src/correspondence/fit_reference.cpp
  cpp/src/correspondence/fit.cpp
  # animation/: marker capture to blendshape weights (rigid head motion, bounded least squares,
  # Deng et al. 2006's cross-mapping, marker layouts)
  cpp/src/animation/bounded_least_squares.cpp
  cpp/src/animation/rigid_head_motion.cpp
  cpp/src/animation/stable_markers.cpp
  cpp/src/animation/cross_mapping.cpp
  cpp/src/animation/marker_retargeter.cpp
  cpp/src/animation/symmetric_smoothing.cpp
  cpp/src/animation/marker_layout.cpp
  # parts/: a character's parts moving with its face (riding the skin, following a rigid part)
  cpp/src/parts/surface_binding.cpp
  cpp/src/parts/rigid_part_motion.cpp
)
add_library(blendcore::blendcore ALIAS blendcore)
target_compile_features(blendcore PUBLIC cxx_std_17)
set_target_properties(blendcore PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME blendcore)
target_include_directories(blendcore
  PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
    $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
# Eigen is in the public headers; OpenMesh is an implementation detail of mesh_io.cpp.
target_link_libraries(blendcore PUBLIC Eigen3::Eigen PRIVATE OpenMeshCore)
# METIS is an implementation detail of fill_ordering.cpp (a static libblendcore still needs
# it at its consumers' link time: blendcoreConfig.cmake finds it).
if(BLENDCORE_WITH_METIS)
  target_link_libraries(blendcore PRIVATE METIS::METIS)
  target_compile_definitions(blendcore PRIVATE BLENDCORE_HAVE_METIS=1)
endif()
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(blendcore PRIVATE -Wall -Wextra -Wpedantic)
endif()

# ---- install: library, headers and a CMake package for find_package(blendcore CONFIG) -----
if(NOT DEFINED SKBUILD)
  install(TARGETS blendcore EXPORT blendcoreTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY cpp/include/blendcore DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/generated/blendcore/version.hpp
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/blendcore)
  set(BLENDCORE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/blendcore)
  install(EXPORT blendcoreTargets NAMESPACE blendcore:: DESTINATION ${BLENDCORE_CMAKE_DIR})
  configure_package_config_file(cmake/blendcoreConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/blendcoreConfig.cmake INSTALL_DESTINATION ${BLENDCORE_CMAKE_DIR})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/blendcoreConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/blendcoreConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/blendcoreConfigVersion.cmake
          DESTINATION ${BLENDCORE_CMAKE_DIR})
  if(BLENDCORE_WITH_METIS)
    install(FILES cmake/FindMETIS.cmake DESTINATION ${BLENDCORE_CMAKE_DIR})
  endif()
endif()

# ---- Python module (built by scikit-build-core) -----------------------------------------
if(BLENDCORE_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core MODULE
    python/bindings/module.cpp
    python/bindings/conversions.cpp
    python/bindings/bind_mesh_io.cpp
    python/bindings/bind_operators.cpp
    python/bindings/bind_transfer.cpp
    python/bindings/bind_expression_cloning.cpp
    python/bindings/bind_deformation_transfer.cpp
    python/bindings/bind_correspondence.cpp
    python/bindings/bind_animation.cpp
    python/bindings/bind_parts.cpp
  )
  target_link_libraries(_core PRIVATE blendcore::blendcore)
  target_compile_definitions(_core PRIVATE BLENDCORE_VERSION_INFO="${PROJECT_VERSION}")
  install(TARGETS _core LIBRARY DESTINATION blendcore COMPONENT python)
endif()

# ---- C++ tests ---------------------------------------------------------------------------
if(BLENDCORE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

# ---- fuzz targets (clang, libFuzzer; see scripts/checks/60-fuzz-smoke.sh) ----------------
if(BLENDCORE_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
