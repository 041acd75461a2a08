find_package(GTest REQUIRED)
include(GoogleTest)

# One test file per header, in the subsystem folders of cpp/include/blendcore/ (the
# cross-cutting robustness and concurrency suites at the top). Executables keep the file's name.
set(BLENDCORE_CPP_TESTS
  io/test_validation
  io/test_mesh_io
  transfer/test_cdf_table
  transfer/test_gradient_operator
  transfer/test_structure_aware_transfer
  transfer/test_transfer_error
  geometry/test_contact_shapes
  methods/test_expression_cloning
  methods/test_deformation_transfer
  methods/test_transfer_through_correspondence
  linalg/test_cholesky_solver
  linalg/test_fill_ordering
  correspondence/test_correspondence
  correspondence/test_fit
  correspondence/test_fit_reference
  correspondence/test_profile_start
  animation/test_bounded_least_squares
  animation/test_rigid_head_motion
  animation/test_marker_retargeter
  animation/test_marker_layout
  animation/test_symmetric_smoothing
  parts/test_surface_binding
  parts/test_rigid_part_motion
  test_robustness
  test_concurrency
)
# The meshes built in code, compiled once and shared by every test executable.
add_library(blendcore_test_meshes STATIC test_meshes.cpp)
target_link_libraries(blendcore_test_meshes PUBLIC blendcore::blendcore)
# test_meshes.hpp and expect_invalid.hpp, for the tests in the subsystem folders.
target_include_directories(blendcore_test_meshes PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(blendcore_test_meshes PUBLIC
  BLENDCORE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

foreach(path IN LISTS BLENDCORE_CPP_TESTS)
  get_filename_component(name ${path} NAME)
  add_executable(${name} ${path}.cpp)
  target_link_libraries(${name} PRIVATE blendcore_test_meshes GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()

# Internal pieces of the fast path tested directly (their headers live in cpp/src).
add_executable(test_split_solve linalg/test_split_solve.cpp)
target_include_directories(test_split_solve PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_link_libraries(test_split_solve PRIVATE blendcore_test_meshes GTest::gtest_main)
gtest_discover_tests(test_split_solve DISCOVERY_TIMEOUT 60)
add_executable(test_system_assembly transfer/test_system_assembly.cpp)
target_include_directories(test_system_assembly PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_link_libraries(test_system_assembly PRIVATE blendcore_test_meshes GTest::gtest_main)
gtest_discover_tests(test_system_assembly DISCOVERY_TIMEOUT 60)
add_executable(test_huge_pages utilities/test_huge_pages.cpp)
target_include_directories(test_huge_pages PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_link_libraries(test_huge_pages PRIVATE blendcore_test_meshes GTest::gtest_main)
gtest_discover_tests(test_huge_pages DISCOVERY_TIMEOUT 60)
add_executable(test_thread_count utilities/test_thread_count.cpp)
target_include_directories(test_thread_count PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_link_libraries(test_thread_count PRIVATE blendcore_test_meshes GTest::gtest_main)
gtest_discover_tests(test_thread_count DISCOVERY_TIMEOUT 60)
add_executable(test_step_extrapolation correspondence/test_step_extrapolation.cpp)
target_include_directories(test_step_extrapolation PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_link_libraries(test_step_extrapolation PRIVATE blendcore_test_meshes GTest::gtest_main)
gtest_discover_tests(test_step_extrapolation DISCOVERY_TIMEOUT 60)
# Whether the library was configured with METIS: the test checks metis_available() agrees.
target_compile_definitions(test_fill_ordering PRIVATE
  BLENDCORE_TEST_WITH_METIS=$<BOOL:${BLENDCORE_WITH_METIS}>)
