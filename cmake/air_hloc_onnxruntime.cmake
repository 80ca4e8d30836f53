# The optional ONNX Runtime engine (docs/onnx.md). Sets AIR_HLOC_ONNXRUNTIME_FOUND and the
# imported target air_hloc::onnxruntime. Looked for, in this order:
# - AIR_HLOC_ONNXRUNTIME_ROOT: a prefix with include/ (or include/onnxruntime/) holding
#   onnxruntime_cxx_api.h and lib/ holding libonnxruntime; given, it must be found there;
# - onnxruntime's own CMake config (Debian 13's libonnxruntime-dev, ORT's release builds);
# - the default paths (JetPack: /usr/include/onnxruntime, /usr/lib/<triplet>).
option(AIR_HLOC_USE_ONNXRUNTIME "Build the ONNX Runtime engine where onnxruntime is found" ON)
set(AIR_HLOC_ONNXRUNTIME_ROOT "" CACHE PATH "onnxruntime prefix (include/, lib/)")
set(AIR_HLOC_ONNXRUNTIME_FOUND OFF)
if(NOT AIR_HLOC_USE_ONNXRUNTIME)
  return()
endif()

if(AIR_HLOC_ONNXRUNTIME_ROOT)
  find_path(AIR_HLOC_ORT_INCLUDE_DIR onnxruntime_cxx_api.h
    PATHS ${AIR_HLOC_ONNXRUNTIME_ROOT}/include PATH_SUFFIXES onnxruntime NO_DEFAULT_PATH)
  find_library(AIR_HLOC_ORT_LIBRARY onnxruntime PATHS ${AIR_HLOC_ONNXRUNTIME_ROOT}/lib
    ${AIR_HLOC_ONNXRUNTIME_ROOT}/lib64 NO_DEFAULT_PATH)
  if(NOT AIR_HLOC_ORT_INCLUDE_DIR OR NOT AIR_HLOC_ORT_LIBRARY)
    message(FATAL_ERROR "AIR_HLOC_ONNXRUNTIME_ROOT=${AIR_HLOC_ONNXRUNTIME_ROOT} has no "
      "include/onnxruntime_cxx_api.h and lib/libonnxruntime")
  endif()
else()
  find_package(onnxruntime CONFIG QUIET)
  if(TARGET onnxruntime::onnxruntime)
    add_library(air_hloc::onnxruntime INTERFACE IMPORTED)
    target_link_libraries(air_hloc::onnxruntime INTERFACE onnxruntime::onnxruntime)
    set(AIR_HLOC_ONNXRUNTIME_FOUND ON)
    message(STATUS "ONNX Runtime engine: onnxruntime ${onnxruntime_VERSION} (CMake config)")
    return()
  endif()
  find_path(AIR_HLOC_ORT_INCLUDE_DIR onnxruntime_cxx_api.h PATH_SUFFIXES onnxruntime
    onnxruntime/core/session)
  find_library(AIR_HLOC_ORT_LIBRARY onnxruntime)
endif()

if(AIR_HLOC_ORT_INCLUDE_DIR AND AIR_HLOC_ORT_LIBRARY)
  add_library(air_hloc::onnxruntime INTERFACE IMPORTED)
  target_include_directories(air_hloc::onnxruntime INTERFACE ${AIR_HLOC_ORT_INCLUDE_DIR})
  target_link_libraries(air_hloc::onnxruntime INTERFACE ${AIR_HLOC_ORT_LIBRARY})
  set(AIR_HLOC_ONNXRUNTIME_FOUND ON)
  message(STATUS "ONNX Runtime engine: ${AIR_HLOC_ORT_LIBRARY}, ${AIR_HLOC_ORT_INCLUDE_DIR}")
else()
  message(STATUS "ONNX Runtime engine: not built (onnxruntime not found; docs/onnx.md)")
endif()
