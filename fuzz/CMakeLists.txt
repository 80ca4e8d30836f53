# libFuzzer targets (clang only), built by scripts/fuzz.sh in a plain CMake build
# (-DAIR_HLOC_WITH_ROS=OFF -DAIR_HLOC_FUZZ=ON) that also instruments the core, so that the
# same build runs the sanitizer gtests (scripts/sanitize.sh).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "AIR_HLOC_FUZZ needs clang (libFuzzer): configure with CXX=clang++-14")
endif()

function(air_hloc_fuzzer name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} air_hloc_core)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

air_hloc_fuzzer(map_file_fuzz map_file_fuzz.cc)
target_link_libraries(map_file_fuzz ZLIB::ZLIB)
air_hloc_fuzzer(hloc_io_fuzz hloc_io_fuzz.cc)
target_link_libraries(hloc_io_fuzz air_hloc_eval)
air_hloc_fuzzer(seven_scenes_fuzz seven_scenes_fuzz.cc)
target_link_libraries(seven_scenes_fuzz air_hloc_eval)

# The ROS conversions without catkin: Debian's ROS packages install plain headers and
# libraries, and gencpp makes the package's message header.
find_path(AIR_HLOC_ROSCPP_INCLUDE_DIR ros/serialization.h)
find_path(AIR_HLOC_GENCPP_TEMPLATES msg.h.template PATHS /usr/share/gencpp)
find_program(AIR_HLOC_GENCPP gen_cpp.py PATHS /usr/lib/gencpp)
set(AIR_HLOC_FUZZ_ROS_LIBS)
foreach(lib roscpp roscpp_serialization rostime rosconsole xmlrpcpp cpp_common cv_bridge)
  find_library(AIR_HLOC_LIB_${lib} ${lib})
  if(NOT AIR_HLOC_LIB_${lib})
    message(FATAL_ERROR "AIR_HLOC_FUZZ: lib${lib} not found (scripts/install_deps.sh)")
  endif()
  list(APPEND AIR_HLOC_FUZZ_ROS_LIBS ${AIR_HLOC_LIB_${lib}})
endforeach()
if(NOT AIR_HLOC_ROSCPP_INCLUDE_DIR OR NOT AIR_HLOC_GENCPP OR NOT AIR_HLOC_GENCPP_TEMPLATES)
  message(FATAL_ERROR "AIR_HLOC_FUZZ: roscpp headers or gencpp not found (scripts/install_deps.sh)")
endif()
# Debian's python3, which has genmsg (not one earlier on PATH, e.g. pyenv's).
find_program(AIR_HLOC_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
set(msg_dir ${CMAKE_BINARY_DIR}/fuzz_msgs)
add_custom_command(OUTPUT ${msg_dir}/air_hloc/LocalisationResult.h
  COMMAND ${AIR_HLOC_PYTHON3} ${AIR_HLOC_GENCPP}
    ${PROJECT_SOURCE_DIR}/msg/LocalisationResult.msg -p air_hloc -o ${msg_dir}/air_hloc
    -e ${AIR_HLOC_GENCPP_TEMPLATES} -Iair_hloc:${PROJECT_SOURCE_DIR}/msg
    -Istd_msgs:/usr/share/std_msgs/msg -Igeometry_msgs:/usr/share/geometry_msgs/msg
    -Isensor_msgs:/usr/share/sensor_msgs/msg
  DEPENDS ${PROJECT_SOURCE_DIR}/msg/LocalisationResult.msg
  COMMENT "fuzz: generating air_hloc/LocalisationResult.h" VERBATIM)
add_custom_target(air_hloc_fuzz_msgs DEPENDS ${msg_dir}/air_hloc/LocalisationResult.h)

add_library(air_hloc_fuzz_ros STATIC ${PROJECT_SOURCE_DIR}/src/ros/msg_conversion.cc
  ${PROJECT_SOURCE_DIR}/src/ros/node_options.cc)
add_dependencies(air_hloc_fuzz_ros air_hloc_fuzz_msgs)
target_include_directories(air_hloc_fuzz_ros PUBLIC ${msg_dir} ${AIR_HLOC_ROSCPP_INCLUDE_DIR})
target_link_libraries(air_hloc_fuzz_ros PUBLIC air_hloc_core ${AIR_HLOC_FUZZ_ROS_LIBS})
air_hloc_fuzzer(msg_conversion_fuzz msg_conversion_fuzz.cc)
target_link_libraries(msg_conversion_fuzz air_hloc_fuzz_ros)
air_hloc_fuzzer(node_options_fuzz node_options_fuzz.cc)
target_link_libraries(node_options_fuzz air_hloc_fuzz_ros)
