# A plugin-style project that uses the *installed* blendcore package:
#   cmake -S examples/cpp_consumer -B build/consumer -DCMAKE_PREFIX_PATH=<blendcore prefix>
cmake_minimum_required(VERSION 3.18)
project(blendcore_consumer LANGUAGES CXX)

find_package(blendcore 0.1 CONFIG REQUIRED)

add_executable(blendcore_consumer main.cpp)
target_link_libraries(blendcore_consumer PRIVATE blendcore::blendcore)
