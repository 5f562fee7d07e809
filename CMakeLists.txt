cmake_minimum_required(VERSION 3.20)
project(liesvf VERSION 0.1.0 LANGUAGES CXX)

# liesvf: stable vector fields on Lie groups, C++17 core.
# Plain `cmake -S . -B build` builds the C++ library, apps and tests (no Python needed);
# scikit-build-core (pip install .) sets LIESVF_PYTHON=ON and builds only the library + module.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(LIESVF_PYTHON "Build the pybind11 module liesvf._core" OFF)
option(LIESVF_TESTS "Build the GoogleTest suite" ON)
option(LIESVF_APPS "Build the command-line apps" ON)
option(LIESVF_BENCHMARKS "Build the Google Benchmark programs" OFF)
option(LIESVF_NATIVE "Tune for this CPU (-march=native); never for wheels" OFF)
option(LIESVF_SANITIZE "Build with -fsanitize=address,undefined" OFF)
option(LIESVF_TSAN "Build with -fsanitize=thread" OFF)
option(LIESVF_FUZZ "Build the libFuzzer harness tests/fuzz (clang: -DCMAKE_CXX_COMPILER=clang++-14)" OFF)

# pin's wheel ships its own urdfdom/Eigen under the venv; always prefer Debian's.
list(PREPEND CMAKE_PREFIX_PATH /usr/lib/x86_64-linux-gnu/cmake /usr/lib/x86_64-linux-gnu/urdfdom/cmake /usr/share/eigen3/cmake)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(orocos_kdl REQUIRED)           # no imported target: library name orocos-kdl
find_package(urdfdom REQUIRED)              # must not be given a version
find_package(nlohmann_json 3 REQUIRED)
find_package(yaml-cpp REQUIRED)             # Debian's libyaml-cpp-dev (0.7: target yaml-cpp; 0.8: yaml-cpp::yaml-cpp)
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra)
if(LIESVF_NATIVE)
  add_compile_options(-march=native)
endif()
if(LIESVF_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()
if(LIESVF_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# --- the library -------------------------------------------------------------------------------
# cpp/src/field (the learned fields: chart, flows, loader, evaluator, SIMD kernels, task-space adapters),
# cpp/src/scene (obstacles, signed distances, YAML / URDF scenes), cpp/src/control (robot, controller, rate loop,
# simulator), cpp/src/io (file reading, URDF parsing), cpp/src/version.cpp; the Lie groups are header-only.
file(GLOB_RECURSE LIESVF_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cpp/src/*.cpp)
add_library(liesvf ${LIESVF_SOURCES})
add_library(liesvf::liesvf ALIAS liesvf)
find_library(OROCOS_KDL_LIBRARY NAMES orocos-kdl REQUIRED)
# TinyXML (urdfdom's own XML parser, a dependency of liburdfdom-dev): io/urdf_parse.cpp pre-checks URDF text with it.
find_library(TINYXML_LIBRARY NAMES tinyxml REQUIRED)
target_include_directories(liesvf PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:include>)
target_include_directories(liesvf SYSTEM PUBLIC ${orocos_kdl_INCLUDE_DIRS} ${urdfdom_INCLUDE_DIRS})
target_link_libraries(liesvf PUBLIC Eigen3::Eigen ${OROCOS_KDL_LIBRARY} ${urdfdom_LIBRARIES} Threads::Threads
                             PRIVATE nlohmann_json::nlohmann_json ${TINYXML_LIBRARY})
target_compile_definitions(liesvf PUBLIC LIESVF_VERSION="${PROJECT_VERSION}")
set_target_properties(liesvf PROPERTIES EXPORT_NAME liesvf)
# One precompiled header for the library's sources (and the fuzz target's copy of them): Eigen and the public
# headers were parsed again by each of ~26 sources, in each of the four build trees.
set(LIESVF_LIBRARY_PCH <Eigen/Core> <Eigen/Geometry> <algorithm> <cmath> <limits> <sstream> <string> <vector>
    "${PROJECT_SOURCE_DIR}/cpp/include/liesvf/errors.hpp" "${PROJECT_SOURCE_DIR}/cpp/include/liesvf/lie/lie.hpp"
    "${PROJECT_SOURCE_DIR}/cpp/include/liesvf/field/vector_field.hpp")
target_precompile_headers(liesvf PRIVATE ${LIESVF_LIBRARY_PCH})
# yaml-cpp reads scene files (cpp/src/scene/yaml_loader.cpp); no public header includes it.
if(TARGET yaml-cpp::yaml-cpp)
  target_link_libraries(liesvf PRIVATE yaml-cpp::yaml-cpp)
else()
  target_link_libraries(liesvf PRIVATE yaml-cpp)
endif()

# --- Python module -----------------------------------------------------------------------------
if(LIESVF_PYTHON)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 2.12 CONFIG REQUIRED)
  file(GLOB LIESVF_BINDINGS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bindings/*.cpp)
  # No link-time optimisation: the bindings only call into the (non-LTO) library, and LTO cost ~50 s per link.
  set(CMAKE_INTERPROCEDURAL_OPTIMIZATION OFF)
  pybind11_add_module(_core ${LIESVF_BINDINGS})
  target_link_libraries(_core PRIVATE liesvf)
  if(SKBUILD)
    # The wheel takes the "python" component only (pyproject.toml: install.components), so one build tree can also
    # hold the tests, apps and C++ package (scripts/test.sh builds them all in build/cpp, once).
    install(TARGETS _core LIBRARY DESTINATION liesvf COMPONENT python)
    # The robots of the experiments travel with the wheel (liesvf/resources/urdf).
    install(DIRECTORY urdf/ DESTINATION liesvf/resources/urdf COMPONENT python
            FILES_MATCHING PATTERN "*.urdf" PATTERN "LICENSE*")
  else()
    # Developer build: drop the module next to the sources so `PYTHONPATH=python` works.
    set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_SOURCE_DIR}/python/liesvf)
  endif()
endif()

# The apps, tests, benchmarks and the C++ package also build in a wheel's build tree when asked: scripts/test.sh
# builds the extension and everything ctest runs in one tree, build/cpp (the wheel takes the python component).
# --- apps ------------------------------------------------------------------------------------
if(LIESVF_APPS)
  file(GLOB LIESVF_APP_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cpp/apps/*.cpp)
  foreach(app_src ${LIESVF_APP_SOURCES})
    get_filename_component(app ${app_src} NAME_WE)
    add_executable(${app} ${app_src})
    target_link_libraries(${app} PRIVATE liesvf)
    install(TARGETS ${app} RUNTIME DESTINATION bin COMPONENT dev)
  endforeach()
endif()

# --- tests -----------------------------------------------------------------------------------
if(LIESVF_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One executable per test file, named by its stem (tests/cpp/{lie,field,control}/test_*.cpp and the cross-layer
  # tests/cpp/test_*.cpp): stems must be unique. The shared helpers (alloc_counter.hpp, ...) are in tests/cpp.
  file(GLOB_RECURSE LIESVF_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/cpp/test_*.cpp)
  # One precompiled header for every test: parsing gtest, Eigen, nlohmann/json and the public headers (and the
  # templates they instantiate) was about half of each test file's compile time, in each of the three trees.
  set(LIESVF_TEST_PCH <gtest/gtest.h> <nlohmann/json.hpp> <Eigen/Core> <Eigen/Geometry> <Eigen/LU> <Eigen/SVD>
      <algorithm> <cmath> <cstring> <limits> <map> <random> <sstream> <string> <vector>
      "${PROJECT_SOURCE_DIR}/cpp/include/liesvf/errors.hpp" "${PROJECT_SOURCE_DIR}/cpp/include/liesvf/lie/lie.hpp"
      "${PROJECT_SOURCE_DIR}/cpp/include/liesvf/field/vector_field.hpp"
      "${PROJECT_SOURCE_DIR}/cpp/include/liesvf/control/controller.hpp")
  # The tests' shared helpers and reference SVD, compiled once (each cost ~12-20 s of compile per test file).
  add_library(liesvf_test_support STATIC ${PROJECT_SOURCE_DIR}/tests/cpp/field_test_helpers.cpp
              ${PROJECT_SOURCE_DIR}/tests/cpp/safetensors_writer.cpp ${PROJECT_SOURCE_DIR}/tests/cpp/reference_linalg.cpp
              ${PROJECT_SOURCE_DIR}/tests/cpp/spline_test_helpers.cpp)
  target_include_directories(liesvf_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests/cpp)
  target_link_libraries(liesvf_test_support PUBLIC liesvf GTest::gtest PRIVATE nlohmann_json::nlohmann_json)
  set(LIESVF_PCH_OWNER "")
  foreach(test_src ${LIESVF_TEST_SOURCES})
    get_filename_component(test_name ${test_src} NAME_WE)
    if(TARGET ${test_name})
      message(FATAL_ERROR "two test files have the stem ${test_name} (one executable per stem): ${test_src}")
    endif()
    add_executable(${test_name} ${test_src})
    target_include_directories(${test_name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
    target_link_libraries(${test_name} PRIVATE liesvf liesvf_test_support GTest::gtest GTest::gtest_main
                          nlohmann_json::nlohmann_json)
    target_compile_definitions(${test_name} PRIVATE
      LIESVF_SOURCE_DIR="${PROJECT_SOURCE_DIR}" LIESVF_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
    if(LIESVF_PCH_OWNER)
      target_precompile_headers(${test_name} REUSE_FROM ${LIESVF_PCH_OWNER})
    else()
      target_precompile_headers(${test_name} PRIVATE ${LIESVF_TEST_PCH})
      set(LIESVF_PCH_OWNER ${test_name})
    endif()
    gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cpp)
  endforeach()
endif()

if(LIESVF_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB_RECURSE LIESVF_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/benchmarks/cpp/bench_*.cpp)
  foreach(bench_src ${LIESVF_BENCH_SOURCES})
    get_filename_component(bench ${bench_src} NAME_WE)
    add_executable(${bench} ${bench_src})
    target_link_libraries(${bench} PRIVATE liesvf benchmark::benchmark)
    target_compile_definitions(${bench} PRIVATE LIESVF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endforeach()
endif()

# --- fuzzing: the field-file loader under libFuzzer + ASan/UBSan (sources compiled in, instrumented) ---------
# (A try to build it in the gtests' ASan tree, with -fsanitize=fuzzer-no-link everywhere, made the ASan soak 2.5x
# slower per update, over its CPU-time budget: docs/reliability.md, "The test run".)
if(LIESVF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "LIESVF_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  # The whole field layer (the loader and everything it calls) and the scene's geometry that ModulatedField uses
  # (not its YAML / URDF loaders): it needs neither KDL, urdfdom nor yaml-cpp.
  file(GLOB_RECURSE LIESVF_FIELD_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cpp/src/field/*.cpp)
  list(APPEND LIESVF_FIELD_SOURCES ${PROJECT_SOURCE_DIR}/cpp/src/scene/scene.cpp
       ${PROJECT_SOURCE_DIR}/cpp/src/scene/distance.cpp ${PROJECT_SOURCE_DIR}/cpp/src/scene/checks.cpp)
  # weight_file.cpp (Eigen's eigensolver) compiles longest: listed first so that it does not compile alone at the end.
  list(REMOVE_ITEM LIESVF_FIELD_SOURCES ${PROJECT_SOURCE_DIR}/cpp/src/field/weight_file.cpp)
  list(PREPEND LIESVF_FIELD_SOURCES ${PROJECT_SOURCE_DIR}/cpp/src/field/weight_file.cpp)
  add_executable(fuzz_safetensors ${PROJECT_SOURCE_DIR}/tests/fuzz/fuzz_safetensors.cpp ${LIESVF_FIELD_SOURCES})
  target_include_directories(fuzz_safetensors PRIVATE ${PROJECT_SOURCE_DIR}/cpp/include)
  target_link_libraries(fuzz_safetensors PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
  target_compile_options(fuzz_safetensors PRIVATE -fno-omit-frame-pointer
                         -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
  target_link_options(fuzz_safetensors PRIVATE -fsanitize=fuzzer,address,undefined)
  target_precompile_headers(fuzz_safetensors PRIVATE ${LIESVF_LIBRARY_PCH})
  # Smoke run for ctest: new inputs go to the build tree, never into the committed seed corpus.
  enable_testing()
  file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz_corpus)
  add_test(NAME fuzz_safetensors_smoke
           COMMAND fuzz_safetensors -runs=20000 -seed=1 -max_len=4096 -rss_limit_mb=1024
                   -dict=${PROJECT_SOURCE_DIR}/tests/fuzz/safetensors.dict
                   ${CMAKE_BINARY_DIR}/fuzz_corpus ${PROJECT_SOURCE_DIR}/tests/fuzz/corpus)
  set_tests_properties(fuzz_safetensors_smoke PROPERTIES LABELS fuzz TIMEOUT 300)
endif()

# --- install: a CMake package (find_package(liesvf) -> liesvf::liesvf) ------------------------
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS liesvf EXPORT liesvfTargets COMPONENT dev
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY cpp/include/liesvf DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
install(EXPORT liesvfTargets NAMESPACE liesvf:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liesvf COMPONENT dev)
configure_package_config_file(cmake/liesvfConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/liesvfConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liesvf)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/liesvfConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/liesvfConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/liesvfConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liesvf COMPONENT dev)
