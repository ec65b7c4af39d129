# A project that builds hscara as part of itself: add_subdirectory(hscara), then links
# its own program against hscara::hscara (scripts/test.sh builds it with clang and LTO,
# then compares the clang tool's records of every built-in scenario with the gcc build's:
# scripts/compare_builds.sh).
#   cmake -S tests/consumer -B build-consumer -DHSCARA_SOURCE_DIR=$PWD -DHSCARA_BUILD_TESTS=ON
cmake_minimum_required(VERSION 3.18)
project(hscara_consumer LANGUAGES C)
enable_testing()
add_subdirectory(${HSCARA_SOURCE_DIR} hscara)
add_executable(consumer main.c)
target_link_libraries(consumer PRIVATE hscara::hscara)
add_test(NAME consumer_add_subdirectory COMMAND consumer)
