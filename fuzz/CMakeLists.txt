# libFuzzer targets for the mesh readers (configure with clang and -DBLENDCORE_BUILD_FUZZERS=ON;
# scripts/checks/60-fuzz-smoke.sh shows the whole recipe). The reader sources are compiled
# again here with coverage instrumentation and ASan/UBSan, so the fuzzers see into our checks.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "BLENDCORE_BUILD_FUZZERS needs clang (-fsanitize=fuzzer), got ${CMAKE_CXX_COMPILER_ID}")
endif()

set(BLENDCORE_FUZZ_SANITIZERS "address,undefined" CACHE STRING "Sanitizers for the fuzz targets")
set(_fuzz_flags -fsanitize=${BLENDCORE_FUZZ_SANITIZERS} -fno-sanitize-recover=all
                -fno-omit-frame-pointer -g -O1)

add_library(blendcore_fuzz_io STATIC
  ${PROJECT_SOURCE_DIR}/cpp/src/io/mesh_io.cpp
  ${PROJECT_SOURCE_DIR}/cpp/src/io/mesh_file_check.cpp
  ${PROJECT_SOURCE_DIR}/cpp/src/io/validation.cpp)
target_include_directories(blendcore_fuzz_io
  PUBLIC ${PROJECT_SOURCE_DIR}/cpp/include ${PROJECT_BINARY_DIR}/generated
  PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_compile_features(blendcore_fuzz_io PUBLIC cxx_std_17)
target_link_libraries(blendcore_fuzz_io PUBLIC Eigen3::Eigen OpenMeshCore)
target_compile_options(blendcore_fuzz_io PRIVATE -fsanitize=fuzzer-no-link ${_fuzz_flags})

foreach(format obj ply off stl)
  add_executable(fuzz_read_${format} read_mesh_fuzzer.cpp)
  target_compile_definitions(fuzz_read_${format} PRIVATE BLENDCORE_FUZZ_EXTENSION=".${format}")
  target_compile_options(fuzz_read_${format} PRIVATE -fsanitize=fuzzer ${_fuzz_flags})
  target_link_options(fuzz_read_${format} PRIVATE -fsanitize=fuzzer ${_fuzz_flags})
  target_link_libraries(fuzz_read_${format} PRIVATE blendcore_fuzz_io)
endforeach()
