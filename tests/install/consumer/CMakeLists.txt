# A program of someone else's, built against an installed voxlens (tests/install/run.sh).
cmake_minimum_required(VERSION 3.18)
project(voxlens_consumer CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(voxlens 0.1 REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE voxlens::render voxlens::ingest)
