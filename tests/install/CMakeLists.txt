# A renderer's CMake project using the installed library (tests/install.rs configures it with
# -DCMAKE_PREFIX_PATH=<prefix> and -DLAYERED_REQUEST=<version>).
cmake_minimum_required(VERSION 3.13)
project(layered_consumer C CXX)

find_package(layered ${LAYERED_REQUEST} REQUIRED)

add_executable(app_shared app.c)
target_link_libraries(app_shared PRIVATE layered::layered)

# The same source as C++, linked statically.
configure_file(app.c ${CMAKE_CURRENT_BINARY_DIR}/app.cpp COPYONLY)
add_executable(app_static_cxx ${CMAKE_CURRENT_BINARY_DIR}/app.cpp)
target_link_libraries(app_static_cxx PRIVATE layered::layered_static)
