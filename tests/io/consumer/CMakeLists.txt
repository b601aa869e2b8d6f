# A downstream project that uses the installed dinemo::io component.
cmake_minimum_required(VERSION 3.24)
project(dinemo_io_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(dinemo 0.1 REQUIRED COMPONENTS io)
add_executable(io_consumer main.cpp)
target_link_libraries(io_consumer PRIVATE dinemo::io)
