cmake_minimum_required(VERSION 3.16)
project(air_hloc CXX)

# Builds as a catkin package (default) or, with -DAIR_HLOC_WITH_ROS=OFF, as a plain CMake
# project with only the core library, the tools and the gtests.
option(AIR_HLOC_WITH_ROS "Build the ROS node and messages (needs catkin)" ON)
# Off by default: a -march=native binary can fault on another CPU, and it changes Eigen's
# alignment against downstream code. Turn on only when building on the robot itself; the
# float16 decode and the matcher scan pick F16C/AVX2 at run time anyway.
option(AIR_HLOC_NATIVE "Optimise for the build machine's CPU (-march=native)" OFF)
# AddressSanitizer + UndefinedBehaviorSanitizer over everything built (scripts/sanitize.sh).
option(AIR_HLOC_SANITIZE "Build with ASan and UBSan (any finding aborts)" OFF)
# libFuzzer targets in fuzz/ (clang, plain CMake build; scripts/fuzz.sh). Implies
# AIR_HLOC_SANITIZE, and instruments the core for coverage, so that one build serves the
# fuzzers and the sanitizer gtests.
option(AIR_HLOC_FUZZ "Build the libFuzzer targets (clang)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# GCC 12 reports false "may be used uninitialized" inside Eigen's vectorised kernels.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-maybe-uninitialized)
endif()
# Lock annotations (util/mutex.h) are checked wherever clang builds: the sanitizer and fuzz
# builds, and scripts/check_thread_safety.sh for the ROS layer.
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_compile_options(-Werror=thread-safety)
endif()
if(AIR_HLOC_FUZZ)
  set(AIR_HLOC_SANITIZE ON)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(AIR_HLOC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(AIR_HLOC_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native AIR_HLOC_HAS_MARCH_NATIVE)
  if(AIR_HLOC_HAS_MARCH_NATIVE)
    add_compile_options(-march=native)
  endif()
endif()

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d dnn)
find_package(Eigen3 REQUIRED)
find_package(Ceres REQUIRED)
# Debian's Ceres config names BLAS/LAPACK by absolute path (/usr/lib/<triplet>/...). In a
# cross build those are the sysroot's: re-root them there, or drop them when absent (the
# shared libceres records its own dependencies).
if(CMAKE_CROSSCOMPILING AND CMAKE_SYSROOT AND TARGET Ceres::ceres)
  get_target_property(ceres_libs Ceres::ceres INTERFACE_LINK_LIBRARIES)
  set(ceres_fixed)
  foreach(lib IN LISTS ceres_libs)
    if(IS_ABSOLUTE "${lib}" AND NOT EXISTS "${lib}")
      if(EXISTS "${CMAKE_SYSROOT}${lib}")
        list(APPEND ceres_fixed "${CMAKE_SYSROOT}${lib}")
      endif()
    else()
      list(APPEND ceres_fixed "${lib}")
    endif()
  endforeach()
  set_property(TARGET Ceres::ceres PROPERTY INTERFACE_LINK_LIBRARIES "${ceres_fixed}")
endif()
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)  # CRC-32 of the map file
find_package(Boost REQUIRED)  # header-only: Boost.Math's chi-square quantile (correction gate)
# FindHDF5 probes with a C test program, and the plain (catkin-free) builds enable only C++.
enable_language(C)
find_package(HDF5 REQUIRED COMPONENTS C)  # hloc's feature files (libhdf5-dev)
find_package(OpenSSL REQUIRED)  # SHA-256 of backend model files (libssl-dev)
include(cmake/air_hloc_onnxruntime.cmake)  # optional second ONNX engine
find_path(CBLAS_INCLUDE_DIR cblas.h PATHS /usr/include/x86_64-linux-gnu/openblas-pthread
          /usr/include/aarch64-linux-gnu/openblas-pthread /usr/include/openblas)
find_library(OPENBLAS_LIBRARY NAMES openblas)
if(NOT CBLAS_INCLUDE_DIR OR NOT OPENBLAS_LIBRARY)
  message(FATAL_ERROR "OpenBLAS not found: install libopenblas-dev")
endif()

if(AIR_HLOC_WITH_ROS)
  set(AIR_HLOC_ROS_PACKAGES roscpp std_msgs std_srvs sensor_msgs geometry_msgs
      diagnostic_msgs tf2 tf2_ros tf2_msgs cv_bridge image_transport diagnostic_updater rosbag
      visualization_msgs nodelet pluginlib message_generation)
  find_package(catkin REQUIRED COMPONENTS ${AIR_HLOC_ROS_PACKAGES})
  add_message_files(FILES LocalisationResult.msg)
  add_service_files(FILES Relocalise.srv LoadMap.srv)
  generate_messages(DEPENDENCIES std_msgs sensor_msgs geometry_msgs)
  # Public headers include Eigen, Ceres and OpenCV (core) and roscpp, tf2_ros,
  # image_transport, diagnostic_updater, std_srvs and visualization_msgs (ros/): downstream
  # packages get them all. Ceres
  # and Eigen export CMake targets only, which catkin's DEPENDS cannot pass on, so the
  # package's CMake config finds them (cmake/air_hloc-extras.cmake).
  catkin_package(
    INCLUDE_DIRS include
    LIBRARIES air_hloc_core air_hloc_eval air_hloc_sim air_hloc_ros
    CATKIN_DEPENDS roscpp std_msgs std_srvs sensor_msgs geometry_msgs visualization_msgs tf2_ros
      image_transport diagnostic_updater message_runtime
    DEPENDS OpenCV
    CFG_EXTRAS air_hloc-extras.cmake)
  set(AIR_HLOC_BIN_DIR ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION})
else()
  set(AIR_HLOC_BIN_DIR ${CMAKE_BINARY_DIR}/bin)
  enable_testing()
endif()

# ---------------------------------------------------------------------------------------
# Libraries, none with ROS includes (docs/architecture.md):
# - air_hloc_core: the runtime, all that the node links: geometry, features and their
#   backends, retrieval, the map model and its file, pose, tracking, util, the option
#   registry, the localiser.
# - air_hloc_eval: making and judging maps offline: the map builder and triangulation, the
#   dataset readers, the COLMAP/hloc importers and exporters, metrics and calibration. The
#   node only loads maps and never reads a dataset, so none of it is in the runtime.
# - air_hloc_sim: the scene generator, for tests, fixtures and benchmarks.
add_library(air_hloc_core
  src/core/geometry/rigid3.cc
  src/core/geometry/camera.cc
  src/core/geometry/pose_covariance.cc
  src/core/features/sift.cc
  src/core/features/descriptor_precision.cc
  src/core/features/matcher.cc
  src/core/features/guided_matching.cc
  src/core/features/backend.cc
  src/core/features/onnx_config.cc
  src/core/features/onnx_features.cc
  src/core/features/onnx_engine.cc
  src/core/features/onnx_engine_opencv.cc
  src/core/features/onnx_sparse.cc
  src/core/retrieval/vlad.cc
  src/core/retrieval/air.cc
  src/core/retrieval/index.cc
  src/core/map/map.cc
  src/core/map/map_file.cc
  src/core/map/map_file_layout.cc
  src/core/map/map_file_sections.cc
  src/core/map/map_file_features.cc
  src/core/map/descriptor_codec.cc
  src/core/map/chance_similarity.cc
  src/core/pose/p3p.cc
  src/core/pose/absolute_pose.cc
  src/core/pose/refine.cc
  src/core/pose/pose_confidence.cc
  src/core/pose/trust_model.cc
  src/core/tracking/correction_gate.cc
  src/core/util/byte_io.cc
  src/core/util/file_util.cc
  src/core/util/mapped_file.cc
  src/core/util/mapping_guard.cc
  src/core/options/option_registry.cc
  src/core/options/localiser_options_registry.cc
  src/core/localise/options.cc
  src/core/localise/correspondences.cc
  src/core/localise/match_schedule.cc
  src/core/localise/covisibility.cc
  src/core/localise/pose_from_pairs.cc
  src/core/localiser.cc)
target_include_directories(air_hloc_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> ${OpenCV_INCLUDE_DIRS}
  PRIVATE ${CBLAS_INCLUDE_DIR})
target_link_libraries(air_hloc_core PUBLIC ${OpenCV_LIBS} Eigen3::Eigen Ceres::ceres
  Threads::Threads PRIVATE ${OPENBLAS_LIBRARY} ZLIB::ZLIB Boost::headers OpenSSL::Crypto)
if(AIR_HLOC_ONNXRUNTIME_FOUND)
  target_sources(air_hloc_core PRIVATE src/core/features/onnx_engine_ort.cc)
  target_link_libraries(air_hloc_core PRIVATE air_hloc::onnxruntime)
  set_source_files_properties(src/core/features/onnx_engine.cc PROPERTIES
    COMPILE_DEFINITIONS AIR_HLOC_WITH_ONNXRUNTIME)
endif()
# The matcher's 32-byte vector helpers are always inlined, so GCC's notes that passing them
# without AVX has another ABI never apply.
set_source_files_properties(src/core/features/matcher.cc PROPERTIES COMPILE_OPTIONS -Wno-psabi)

add_library(air_hloc_eval
  src/core/map/builder.cc
  src/core/map/triangulation.cc
  src/core/dataset/seven_scenes.cc
  src/core/dataset/cambridge.cc
  src/core/dataset/dataset.cc
  src/core/dataset/hloc_io.cc
  src/core/eval/metrics.cc
  src/core/eval/localise_log.cc
  src/core/eval/calibration.cc
  src/core/eval/trust_calibration.cc
  src/core/eval/image_degradation.cc
  src/core/eval/csv_table.cc
  src/core/eval/sweep.cc
  src/core/io/colmap_model.cc
  src/core/io/colmap_binary.cc
  src/core/io/colmap_text.cc
  src/core/io/colmap_map.cc
  src/core/io/hloc_features.cc)
target_include_directories(air_hloc_eval PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(air_hloc_eval PUBLIC air_hloc_core PRIVATE ${HDF5_C_LIBRARIES})

add_library(air_hloc_sim src/core/sim/scene_generator.cc)
target_link_libraries(air_hloc_sim PUBLIC air_hloc_core)
set_target_properties(air_hloc_core air_hloc_eval air_hloc_sim PROPERTIES
  POSITION_INDEPENDENT_CODE ON)

# ---------------------------------------------------------------------------------------
# Command-line tools. CLI11 is header-only (libcli11-dev).
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp)
if(NOT CLI11_INCLUDE_DIR)
  message(FATAL_ERROR "CLI11 not found: install libcli11-dev")
endif()
# air_hloc_tool(name source [libraries]): links air_hloc_core and the libraries given.
function(air_hloc_tool name source)
  add_executable(${name} ${source})
  target_include_directories(${name} PRIVATE ${CLI11_INCLUDE_DIR})
  target_link_libraries(${name} air_hloc_core ${ARGN})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${AIR_HLOC_BIN_DIR})
endfunction()
air_hloc_tool(air_hloc_generate_scene src/tools/generate_scene_main.cc air_hloc_sim)
air_hloc_tool(air_hloc_build_map src/tools/build_map_main.cc air_hloc_eval)
air_hloc_tool(air_hloc_localise src/tools/localise_main.cc air_hloc_eval)
air_hloc_tool(air_hloc_evaluate src/tools/evaluate_main.cc air_hloc_eval)
air_hloc_tool(air_hloc_sweep src/tools/sweep_main.cc air_hloc_eval)
air_hloc_tool(air_hloc_calibrate src/tools/calibrate_main.cc air_hloc_eval)
air_hloc_tool(air_hloc_import src/tools/import_main.cc air_hloc_eval)
air_hloc_tool(air_hloc_export_colmap src/tools/export_colmap_main.cc air_hloc_eval)
air_hloc_tool(air_hloc_check_model src/tools/check_model_main.cc)

# Matcher micro-benchmark (Google Benchmark, libbenchmark-dev); optional.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(air_hloc_matcher_bench bench/matcher_bench.cc)
  target_include_directories(air_hloc_matcher_bench PRIVATE ${CBLAS_INCLUDE_DIR})
  target_link_libraries(air_hloc_matcher_bench air_hloc_core ${OPENBLAS_LIBRARY}
    benchmark::benchmark)
  set_target_properties(air_hloc_matcher_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
    ${AIR_HLOC_BIN_DIR})
endif()
# Map load time and resident memory, full load against memory mapping (docs/benchmarks.md).
air_hloc_tool(air_hloc_map_load_bench bench/map_load_bench.cc)
# Camera models: the core's undistortion and projection against OpenCV's (docs/benchmarks.md).
air_hloc_tool(air_hloc_camera_bench bench/camera_bench.cc)
# SIFT/VLAD against ONNX backends, per image (docs/benchmarks.md).
air_hloc_tool(air_hloc_backend_bench bench/backend_bench.cc air_hloc_eval)

# ---------------------------------------------------------------------------------------
# ROS layer: conversion and scheduling only.
if(AIR_HLOC_WITH_ROS)
  add_library(air_hloc_ros
    src/ros/msg_conversion.cc
    src/ros/tf_bridge.cc
    src/ros/node_options.cc
    src/ros/map_display.cc
    src/ros/node.cc
    src/ros/node_start.cc
    src/ros/node_controls.cc)
  target_include_directories(air_hloc_ros PUBLIC include ${catkin_INCLUDE_DIRS})
  target_link_libraries(air_hloc_ros air_hloc_core ${catkin_LIBRARIES})
  add_dependencies(air_hloc_ros ${PROJECT_NAME}_generate_messages_cpp ${catkin_EXPORTED_TARGETS})

  add_executable(air_hloc_node src/ros/node_main.cc)
  target_link_libraries(air_hloc_node air_hloc_ros)

  # The nodelet (nodelet_plugins.xml, exported in package.xml) around the same LocaliserNode.
  add_library(air_hloc_nodelet src/ros/nodelet.cc)
  target_link_libraries(air_hloc_nodelet air_hloc_ros)

  # Decode cost of compressed images against the raw path (docs/benchmarks.md).
  add_executable(air_hloc_decode_bench bench/compressed_decode_bench.cc)
  target_include_directories(air_hloc_decode_bench PRIVATE ${CLI11_INCLUDE_DIR})
  target_link_libraries(air_hloc_decode_bench air_hloc_ros)

  add_executable(air_hloc_make_bag src/ros/make_bag_main.cc)
  target_include_directories(air_hloc_make_bag PRIVATE ${CLI11_INCLUDE_DIR})
  target_link_libraries(air_hloc_make_bag air_hloc_ros air_hloc_eval)

  install(TARGETS air_hloc_core air_hloc_eval air_hloc_sim air_hloc_ros air_hloc_nodelet
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
  # Every executable but the tests: the node, the map workflow's tools and the benches.
  install(TARGETS air_hloc_node air_hloc_make_bag air_hloc_generate_scene air_hloc_build_map
    air_hloc_localise air_hloc_evaluate air_hloc_sweep air_hloc_calibrate
    air_hloc_map_load_bench air_hloc_camera_bench air_hloc_import air_hloc_export_colmap
    air_hloc_check_model air_hloc_backend_bench air_hloc_decode_bench RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  if(TARGET air_hloc_matcher_bench)
    install(TARGETS air_hloc_matcher_bench RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  endif()
  install(DIRECTORY include/air_hloc/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
  install(DIRECTORY launch config rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  install(PROGRAMS scripts/wait_for_service.py scripts/replay_report.py
    DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/scripts)
endif()

# ---------------------------------------------------------------------------------------
# Tests: one gtest file per unit.
if(AIR_HLOC_WITH_ROS AND CATKIN_ENABLE_TESTING)
  set(AIR_HLOC_TESTS ON)
elseif(NOT AIR_HLOC_WITH_ROS)
  set(AIR_HLOC_TESTS ON)
  find_package(GTest REQUIRED)
endif()

if(AIR_HLOC_TESTS)
  # Tests run the CLI tools from here. Cross-compiled, with no binfmt handler for the target
  # (containers, CI), a test cannot exec them directly: generated wrappers run each through
  # the emulator instead.
  set(AIR_HLOC_TEST_TOOL_DIR ${AIR_HLOC_BIN_DIR})
  if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
    set(AIR_HLOC_TEST_TOOL_DIR ${CMAKE_BINARY_DIR}/emulated_bin)
    string(REPLACE ";" " " emulator "${CMAKE_CROSSCOMPILING_EMULATOR}")
    # Every tool a test runs (cli, colmap_import, onnx and onnx_engine tests).
    foreach(tool air_hloc_generate_scene air_hloc_build_map air_hloc_localise air_hloc_evaluate
        air_hloc_sweep air_hloc_calibrate air_hloc_check_model air_hloc_import
        air_hloc_export_colmap)
      if(NOT TARGET ${tool})
        continue()
      endif()
      file(GENERATE OUTPUT ${AIR_HLOC_TEST_TOOL_DIR}/${tool}
        CONTENT "#!/bin/sh\nexec ${emulator} $<TARGET_FILE:${tool}> \"$@\"\n"
        FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE
          WORLD_READ WORLD_EXECUTE)
    endforeach()
  endif()
  function(air_hloc_gtest name)
    if(AIR_HLOC_WITH_ROS)
      catkin_add_gtest(${name} ${ARGN} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      target_link_libraries(${name} GTest::gtest_main)  # catkin links gtest without main
    else()
      add_executable(${name} ${ARGN})
      target_link_libraries(${name} GTest::gtest GTest::gtest_main)
      add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    endif()
    # Every library: the shared test support (test/support/) generates scenes and builds
    # maps from them.
    target_link_libraries(${name} air_hloc_core air_hloc_eval air_hloc_sim)
    target_compile_definitions(${name} PRIVATE
      AIR_HLOC_BIN_DIR="${AIR_HLOC_TEST_TOOL_DIR}"
      AIR_HLOC_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  endfunction()

  air_hloc_gtest(parallel_test test/parallel_test.cc)
  air_hloc_gtest(rigid3_test test/rigid3_test.cc)
  air_hloc_gtest(camera_test test/camera_test.cc)
  air_hloc_gtest(pose_covariance_test test/pose_covariance_test.cc)
  air_hloc_gtest(correction_gate_test test/correction_gate_test.cc)
  air_hloc_gtest(sift_test test/sift_test.cc)
  air_hloc_gtest(matcher_test test/matcher_test.cc)
  air_hloc_gtest(vlad_test test/vlad_test.cc)
  air_hloc_gtest(air_test test/air_test.cc)
  air_hloc_gtest(covisibility_test test/covisibility_test.cc)
  air_hloc_gtest(chance_similarity_test test/chance_similarity_test.cc)
  air_hloc_gtest(index_test test/index_test.cc)
  air_hloc_gtest(map_file_test test/map_file_test.cc)
  air_hloc_gtest(descriptor_codec_test test/descriptor_codec_test.cc)
  air_hloc_gtest(map_overwrite_test test/map_overwrite_test.cc)
  air_hloc_gtest(triangulation_test test/triangulation_test.cc)
  air_hloc_gtest(builder_test test/builder_test.cc)
  air_hloc_gtest(p3p_test test/p3p_test.cc)
  air_hloc_gtest(absolute_pose_test test/absolute_pose_test.cc)
  air_hloc_gtest(refine_test test/refine_test.cc)
  air_hloc_gtest(pose_confidence_test test/pose_confidence_test.cc)
  air_hloc_gtest(trust_model_test test/trust_model_test.cc)
  air_hloc_gtest(seven_scenes_test test/seven_scenes_test.cc)
  air_hloc_gtest(cambridge_test test/cambridge_test.cc)
  air_hloc_gtest(hloc_io_test test/hloc_io_test.cc)
  air_hloc_gtest(metrics_test test/metrics_test.cc)
  air_hloc_gtest(calibration_test test/calibration_test.cc)
  air_hloc_gtest(image_degradation_test test/image_degradation_test.cc)
  air_hloc_gtest(scene_generator_test test/scene_generator_test.cc)
  air_hloc_gtest(localiser_test test/localiser_test.cc)
  air_hloc_gtest(option_registry_test test/option_registry_test.cc)
  air_hloc_gtest(sweep_test test/sweep_test.cc)
  air_hloc_gtest(end_to_end_test test/end_to_end_test.cc)
  air_hloc_gtest(backend_test test/backend_test.cc)
  air_hloc_gtest(colmap_model_test test/colmap_model_test.cc)
  air_hloc_gtest(colmap_import_test test/colmap_import_test.cc)
  add_dependencies(colmap_import_test air_hloc_import air_hloc_export_colmap air_hloc_build_map
    air_hloc_localise air_hloc_evaluate)
  # Tiny fixed-weight ONNX models for the ONNX backend tests, made at build time by
  # Debian's python3-onnx (no downloaded weights).
  find_program(AIR_HLOC_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  set(AIR_HLOC_TEST_ONNX_DIR ${CMAKE_CURRENT_BINARY_DIR}/test_onnx)
  set(AIR_HLOC_TEST_ONNX_FILES)
  foreach(model dense sparse global)
    list(APPEND AIR_HLOC_TEST_ONNX_FILES ${AIR_HLOC_TEST_ONNX_DIR}/${model}.onnx
      ${AIR_HLOC_TEST_ONNX_DIR}/${model}.cfg)
  endforeach()
  add_custom_command(OUTPUT ${AIR_HLOC_TEST_ONNX_FILES}
    COMMAND ${AIR_HLOC_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_test_onnx.py
      --out ${AIR_HLOC_TEST_ONNX_DIR}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_test_onnx.py
    COMMENT "ONNX test models" VERBATIM)
  add_custom_target(air_hloc_test_onnx_models DEPENDS ${AIR_HLOC_TEST_ONNX_FILES})
  foreach(test onnx_test onnx_sparse_test)
    air_hloc_gtest(${test} test/${test}.cc)
    add_dependencies(${test} air_hloc_test_onnx_models air_hloc_check_model air_hloc_build_map
      air_hloc_localise air_hloc_evaluate)
    target_compile_definitions(${test} PRIVATE AIR_HLOC_TEST_ONNX_DIR="${AIR_HLOC_TEST_ONNX_DIR}")
  endforeach()
  # One tiny model per common operator and opset (scripts/onnx_op_support.sh's table).
  set(AIR_HLOC_TEST_OP_DIR ${CMAKE_CURRENT_BINARY_DIR}/test_op_models)
  add_custom_command(OUTPUT ${AIR_HLOC_TEST_OP_DIR}/op.cfg
    COMMAND ${AIR_HLOC_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_op_models.py
      --out ${AIR_HLOC_TEST_OP_DIR}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_op_models.py
    COMMENT "ONNX operator models" VERBATIM)
  add_custom_target(air_hloc_op_models DEPENDS ${AIR_HLOC_TEST_OP_DIR}/op.cfg)
  air_hloc_gtest(onnx_engine_test test/onnx_engine_test.cc)
  add_dependencies(onnx_engine_test air_hloc_test_onnx_models air_hloc_op_models
    air_hloc_check_model)
  target_compile_definitions(onnx_engine_test PRIVATE
    AIR_HLOC_TEST_ONNX_DIR="${AIR_HLOC_TEST_ONNX_DIR}" AIR_HLOC_TEST_OP_DIR="${AIR_HLOC_TEST_OP_DIR}")
  air_hloc_gtest(cli_test test/cli_test.cc)
  add_dependencies(cli_test air_hloc_generate_scene air_hloc_build_map air_hloc_localise
    air_hloc_evaluate air_hloc_calibrate)

  if(AIR_HLOC_WITH_ROS)
    air_hloc_gtest(msg_conversion_test test/msg_conversion_test.cc)
    target_link_libraries(msg_conversion_test air_hloc_ros)
    air_hloc_gtest(camera_info_localise_test test/camera_info_localise_test.cc)
    target_link_libraries(camera_info_localise_test air_hloc_ros)
    air_hloc_gtest(tf_bridge_test test/tf_bridge_test.cc)
    target_link_libraries(tf_bridge_test air_hloc_ros)
    air_hloc_gtest(time_util_test test/time_util_test.cc)
    target_link_libraries(time_util_test air_hloc_ros)
    air_hloc_gtest(node_options_test test/node_options_test.cc)
    target_link_libraries(node_options_test air_hloc_ros)
    add_dependencies(node_options_test air_hloc_localise air_hloc_calibrate air_hloc_sweep)  # --help
    air_hloc_gtest(map_display_test test/map_display_test.cc)
    target_link_libraries(map_display_test air_hloc_ros)

    # Fixtures for the rostests, made at build time by the project's own tools: a small
    # generated scene (2 x 40 mapping, 1 x 24 query frames at 320 x 240), its map and a bag
    # of the query sequence with a drifting VIO.
    set(AIR_HLOC_FIXTURE_DIR ${CMAKE_CURRENT_BINARY_DIR}/test_fixtures)
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
      COMMAND ${CMAKE_COMMAND} -E rm -rf ${AIR_HLOC_FIXTURE_DIR}/scene
      COMMAND air_hloc_generate_scene --out ${AIR_HLOC_FIXTURE_DIR}/scene --seed 3 --width 320
        --height 240 --focal 262.5 --db-sequences 2 --db-frames-per-seq 40 --query-sequences 1
        --query-frames-per-seq 24
      COMMAND ${CMAKE_COMMAND} -E touch ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
      DEPENDS air_hloc_generate_scene
      COMMENT "rostest fixtures: generating a scene" VERBATIM)
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/fixture.map
      COMMAND air_hloc_build_map --dataset ${AIR_HLOC_FIXTURE_DIR}/scene
        --out ${AIR_HLOC_FIXTURE_DIR}/fixture.map --quiet
      DEPENDS air_hloc_build_map ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
      COMMENT "rostest fixtures: building the map" VERBATIM)
    # Half the mapping frames, for ~load_map's swap (test/controls.test).
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/fixture_small.map
      COMMAND air_hloc_build_map --dataset ${AIR_HLOC_FIXTURE_DIR}/scene
        --out ${AIR_HLOC_FIXTURE_DIR}/fixture_small.map --max-images 40 --quiet
      DEPENDS air_hloc_build_map ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
      COMMENT "rostest fixtures: building the half-size map" VERBATIM)
    # 4 Hz: the generated query frames are about 0.25 m apart, so about 1 m/s.
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/fixture.bag
        ${AIR_HLOC_FIXTURE_DIR}/fixture.ground_truth.csv
      COMMAND air_hloc_make_bag --dataset ${AIR_HLOC_FIXTURE_DIR}/scene
        --out ${AIR_HLOC_FIXTURE_DIR}/fixture.bag --rate 4 --drift 0.01 --seed 1
      DEPENDS air_hloc_make_bag ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
      COMMENT "rostest fixtures: writing the bag" VERBATIM)
    # The same sequence with every 5th picture from elsewhere and a 2 m VIO jump at frame 12,
    # for the correction gate (test/gate.test).
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/fixture_gate.bag
        ${AIR_HLOC_FIXTURE_DIR}/fixture_gate.ground_truth.csv
      COMMAND air_hloc_make_bag --dataset ${AIR_HLOC_FIXTURE_DIR}/scene
        --out ${AIR_HLOC_FIXTURE_DIR}/fixture_gate.bag --rate 4 --drift 0.01 --seed 1
        --inject-every 5 --vio-jump-at 12 --vio-jump 2
      DEPENDS air_hloc_make_bag ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
      COMMENT "rostest fixtures: writing the gate bag" VERBATIM)
    # An out-of-map place hung with the same pictures (test/foreign.test): its frames match
    # the fixture map well but are not in it; every 4th frame of the bag shows one.
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/foreign.stamp
      COMMAND ${CMAKE_COMMAND} -E rm -rf ${AIR_HLOC_FIXTURE_DIR}/foreign
      COMMAND air_hloc_generate_scene --out ${AIR_HLOC_FIXTURE_DIR}/foreign --seed 3
        --foreign-layout-seed 11 --width 320 --height 240 --focal 262.5 --db-sequences 1
        --db-frames-per-seq 1 --query-sequences 1 --query-frames-per-seq 8
      COMMAND ${CMAKE_COMMAND} -E touch ${AIR_HLOC_FIXTURE_DIR}/foreign.stamp
      DEPENDS air_hloc_generate_scene
      COMMENT "rostest fixtures: generating a foreign scene with shared pictures" VERBATIM)
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/fixture_foreign.bag
        ${AIR_HLOC_FIXTURE_DIR}/fixture_foreign.ground_truth.csv
      COMMAND air_hloc_make_bag --dataset ${AIR_HLOC_FIXTURE_DIR}/scene
        --out ${AIR_HLOC_FIXTURE_DIR}/fixture_foreign.bag --rate 4 --drift 0.01 --seed 1
        --inject-every 4 --inject-dataset ${AIR_HLOC_FIXTURE_DIR}/foreign
      DEPENDS air_hloc_make_bag ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
        ${AIR_HLOC_FIXTURE_DIR}/foreign.stamp
      COMMENT "rostest fixtures: writing the foreign-frames bag" VERBATIM)
    # The query sequence's first 12 frames as JPEG (sensor_msgs/CompressedImage), as robots
    # record them (test/compressed_replay.test).
    add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/compressed.bag
        ${AIR_HLOC_FIXTURE_DIR}/compressed.ground_truth.csv
      COMMAND air_hloc_make_bag --dataset ${AIR_HLOC_FIXTURE_DIR}/scene
        --out ${AIR_HLOC_FIXTURE_DIR}/compressed.bag --rate 4 --drift 0.01 --seed 1
        --compressed jpeg --max-frames 12
      DEPENDS air_hloc_make_bag ${AIR_HLOC_FIXTURE_DIR}/scene.stamp
      COMMENT "rostest fixtures: writing the compressed bag" VERBATIM)
    # Maps of the generated ONNX models (test/onnx_node.test): dense and sparse local
    # features, each with the ONNX global descriptor.
    foreach(local dense sparse)
      add_custom_command(OUTPUT ${AIR_HLOC_FIXTURE_DIR}/fixture_onnx_${local}.map
        COMMAND air_hloc_build_map --dataset ${AIR_HLOC_FIXTURE_DIR}/scene
          --out ${AIR_HLOC_FIXTURE_DIR}/fixture_onnx_${local}.map --quiet
          --local-onnx ${AIR_HLOC_TEST_ONNX_DIR}/${local}.onnx --local-onnx-kind ${local}
          --local-onnx-config ${AIR_HLOC_TEST_ONNX_DIR}/${local}.cfg
          --global-onnx ${AIR_HLOC_TEST_ONNX_DIR}/global.onnx
          --global-onnx-config ${AIR_HLOC_TEST_ONNX_DIR}/global.cfg
        DEPENDS air_hloc_build_map ${AIR_HLOC_FIXTURE_DIR}/scene.stamp ${AIR_HLOC_TEST_ONNX_FILES}
        COMMENT "rostest fixtures: building the ONNX ${local} map" VERBATIM)
    endforeach()
    add_custom_target(air_hloc_test_fixtures DEPENDS ${AIR_HLOC_FIXTURE_DIR}/fixture.map
      ${AIR_HLOC_FIXTURE_DIR}/fixture_onnx_dense.map ${AIR_HLOC_FIXTURE_DIR}/fixture_onnx_sparse.map
      ${AIR_HLOC_FIXTURE_DIR}/fixture.bag ${AIR_HLOC_FIXTURE_DIR}/fixture_gate.bag
      ${AIR_HLOC_FIXTURE_DIR}/fixture_foreign.bag ${AIR_HLOC_FIXTURE_DIR}/compressed.bag
      ${AIR_HLOC_FIXTURE_DIR}/fixture_small.map)
    if(TARGET tests)
      add_dependencies(tests air_hloc_test_fixtures)
    endif()

    # rostests: C++ checker nodes (gtest), so that they can use every message type and a
    # real tf2 buffer. The .test files get the fixture folder substituted.
    find_package(rostest REQUIRED)
    # checker: the checker's source (test/NAME_check.cc unless given).
    function(air_hloc_rostest name)
      set(checker test/${name}_check.cc)
      if(ARGN)
        set(checker ${ARGN})
      endif()
      configure_file(test/${name}.test ${CMAKE_CURRENT_BINARY_DIR}/test/${name}.test @ONLY)
      add_rostest_gtest(air_hloc_${name}_check ${CMAKE_CURRENT_BINARY_DIR}/test/${name}.test
        ${checker})
      # The checkers read the fixture scene (test/ros_test_util.h): the dataset reader.
      target_link_libraries(air_hloc_${name}_check air_hloc_ros air_hloc_eval)
      add_dependencies(air_hloc_${name}_check air_hloc_test_fixtures air_hloc_node)
    endfunction()
    air_hloc_rostest(replay)
    air_hloc_rostest(gate test/replay_check.cc)
    air_hloc_rostest(foreign test/replay_check.cc)
    air_hloc_rostest(service)
    air_hloc_rostest(bad_input)
    air_hloc_rostest(controls)
    # Rostests that run a checker above against another launch: no checker of their own.
    function(air_hloc_rostest_with name checker)
      configure_file(test/${name}.test ${CMAKE_CURRENT_BINARY_DIR}/test/${name}.test @ONLY)
      add_rostest(${CMAKE_CURRENT_BINARY_DIR}/test/${name}.test
        DEPENDENCIES air_hloc_${checker}_check air_hloc_nodelet)
    endfunction()
    air_hloc_rostest_with(compressed_replay replay)
    air_hloc_rostest_with(nodelet service)
    air_hloc_rostest(startup)
    air_hloc_rostest(onnx_node)
  endif()
endif()

if(AIR_HLOC_FUZZ)
  if(AIR_HLOC_WITH_ROS)
    message(FATAL_ERROR "AIR_HLOC_FUZZ builds without catkin: add -DAIR_HLOC_WITH_ROS=OFF")
  endif()
  add_subdirectory(fuzz)
endif()
