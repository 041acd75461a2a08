find_package(GTest REQUIRED)
include(GoogleTest)

# One test file per header of cpp/include/blendcore/.
set(BLENDCORE_CPP_TESTS
  test_validation
  test_cdf_table
  test_gradient_operator
  test_structure_aware_transfer
  test_transfer_error
  test_mesh_io
  test_expression_cloning
  test_robustness
  test_concurrency
  test_cholesky_solver
  test_deformation_transfer
)
foreach(name IN LISTS BLENDCORE_CPP_TESTS)
  add_executable(${name} ${name}.cpp test_meshes.cpp)
  target_link_libraries(${name} PRIVATE blendcore::blendcore GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    BLENDCORE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()
